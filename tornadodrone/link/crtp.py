"""CRTP constants and header packing, as the Crazyflie firmware and cflib use them.

One CRTP packet per UDP datagram: byte 0 is the header ``port << 4 | 0b11 << 2 | channel``,
the rest (<= 30 bytes) the payload. Only the ports and commands TornadoDrone uses are here.
"""

from __future__ import annotations

CONSOLE, PARAM, COMMANDER, MEM, LOGGING, LOCALIZATION = 0x0, 0x2, 0x3, 0x4, 0x5, 0x6
COMMANDER_GENERIC, SETPOINT_HL, SUPERVISOR, PLATFORM, LINKCTRL = 0x7, 0x8, 0x9, 0xD, 0xF

PROTOCOL_VERSION = 12  # >= 12: arming and emergency stop through the supervisor port

# logging
LOG_CH_TOC, LOG_CH_SETTINGS, LOG_CH_DATA = 0, 1, 2
TOC_ITEM_V2, TOC_INFO_V2 = 2, 3
LOG_CREATE_BLOCK, LOG_APPEND_BLOCK, LOG_DELETE_BLOCK = 0, 1, 2
LOG_START, LOG_STOP, LOG_RESET = 3, 4, 5
LOG_CREATE_BLOCK_V2, LOG_APPEND_BLOCK_V2 = 6, 7
# params
PARAM_CH_TOC, PARAM_CH_READ, PARAM_CH_WRITE, PARAM_CH_MISC = 0, 1, 2, 3
# memory
MEM_CH_INFO, MEM_INFO_NBR = 0, 1
# generic commander (port 7)
SETPOINT_STOP, SETPOINT_POSITION = 0, 7
META_NOTIFY_SETPOINT_STOP = 0
# high-level commander (port 8)
HL_STOP, HL_TAKEOFF_2, HL_LAND_2 = 3, 7, 8
# localization (port 6, generic channel 1)
LOC_CH_GENERIC, LOC_EXT_POSE = 1, 8
# supervisor (port 9)
SUP_CH_INFO, SUP_CH_COMMAND = 0, 1
SUP_ARM, SUP_EMERGENCY_STOP, SUP_GET_STATE = 0x01, 0x03, 0x0C

# Log variable type ids (LogTocElement.types) and param type ids (ParamTocElement.types).
LOG_FLOAT, LOG_UINT16 = 0x07, 0x02
PARAM_UINT8, PARAM_FLOAT = 0x08, 0x06


def header(port: int, channel: int) -> int:
    return ((port & 0x0F) << 4) | (0x3 << 2) | (channel & 0x03)


def split_header(byte: int) -> tuple[int, int]:
    """(port, channel) of a header byte."""
    return (byte & 0xF0) >> 4, byte & 0x03
