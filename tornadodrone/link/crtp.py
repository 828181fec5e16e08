"""CRTP constants, header packing and datagram parsing, as the Crazyflie firmware and cflib use them.

One CRTP packet per UDP datagram: byte 0 is the header ``port << 4 | 0b11 << 2 | channel``,
the rest (<= 30 bytes) the payload; a lone ``0xFF`` is the null packet cflib's UDP driver
probes with. Port and command numbers are those of cflib (cflib/crtp/crtpstack.py,
cflib/crazyflie/{log,param,mem,commander,high_level_commander,localization,supervisor}.py)
and the firmware (src/modules/interface/crtp.h).
"""

from __future__ import annotations

from typing import NamedTuple

# Our own table, not imported from cflib: the emulator is the Crazyflie's side of the link, which
# cflib does not implement, and keeping the numbers apart lets the tests hold cflib to them.
CONSOLE, PARAM, COMMANDER, MEM, LOGGING, LOCALIZATION = 0x0, 0x2, 0x3, 0x4, 0x5, 0x6
COMMANDER_GENERIC, SETPOINT_HL, SUPERVISOR, PLATFORM, LINKCTRL = 0x7, 0x8, 0x9, 0xD, 0xF
MAX_PAYLOAD = 30  # bytes after the header (crtp.h CRTP_MAX_DATA_SIZE)
NULL_HEADER = 0xFF

PROTOCOL_VERSION = 12  # >= 12: arming and emergency stop through the supervisor port

# link control (port 15)
LINK_ECHO, LINK_SOURCE, LINK_SINK, LINK_BOOTLOADER = 0, 1, 2, 3
# power commands to the nRF on channel 3, ``[NRF_POWER, cmd, args]`` (cflib utils/power_switch.py)
NRF_POWER = 0xFE
POWER_ALL_OFF, POWER_STM_OFF, POWER_STM_ON, POWER_RESET_INIT, POWER_RESET = 0x01, 0x02, 0x03, 0xFF, 0xF0
# platform (port 13)
PLATFORM_COMMAND, PLATFORM_VERSION = 0, 1
PLATFORM_REQUEST_ARMING = 1
VERSION_GET_PROTOCOL, VERSION_GET_FIRMWARE = 0, 1
# logging
LOG_CH_TOC, LOG_CH_SETTINGS, LOG_CH_DATA = 0, 1, 2
TOC_ITEM_V2, TOC_INFO_V2 = 2, 3
LOG_CREATE_BLOCK, LOG_APPEND_BLOCK, LOG_DELETE_BLOCK = 0, 1, 2
LOG_START, LOG_STOP, LOG_RESET = 3, 4, 5
LOG_CREATE_BLOCK_V2, LOG_APPEND_BLOCK_V2 = 6, 7
LOG_MAX_BLOCKS, LOG_MAX_LEN = 16, 26  # firmware log.c: blocks, data bytes per block
# params
PARAM_CH_TOC, PARAM_CH_READ, PARAM_CH_WRITE, PARAM_CH_MISC = 0, 1, 2, 3
MISC_SETBYNAME, MISC_VALUE_UPDATED, MISC_GET_EXTENDED_TYPE = 0, 1, 2
MISC_PERSISTENT_STORE, MISC_PERSISTENT_GET_STATE, MISC_PERSISTENT_CLEAR = 3, 4, 5
MISC_GET_DEFAULT_VALUE, MISC_GET_EXTENDED_TYPE_V2, MISC_GET_DEFAULT_VALUE_V2 = 6, 7, 8
# memory
MEM_CH_INFO, MEM_CH_READ, MEM_CH_WRITE = 0, 1, 2
MEM_INFO_VER, MEM_INFO_NBR, MEM_INFO_DETAILS = 0, 1, 2
MEM_TYPE_TRAJ = 0x12
# generic commander (port 7): setpoint types (cflib commander.py, firmware crtp_commander_generic.c)
SETPOINT_STOP, SETPOINT_VELOCITY_WORLD_LEGACY, SETPOINT_ZDISTANCE_LEGACY, SETPOINT_HOVER_LEGACY = 0, 1, 2, 5
SETPOINT_FULL_STATE, SETPOINT_POSITION, SETPOINT_VELOCITY_WORLD = 6, 7, 8
SETPOINT_ZDISTANCE, SETPOINT_HOVER, SETPOINT_MANUAL = 9, 10, 11
META_NOTIFY_SETPOINT_STOP = 0
# high-level commander (port 8)
HL_SET_GROUP_MASK, HL_TAKEOFF, HL_LAND, HL_STOP, HL_GO_TO = 0, 1, 2, 3, 4
HL_START_TRAJECTORY, HL_DEFINE_TRAJECTORY, HL_TAKEOFF_2, HL_LAND_2 = 5, 6, 7, 8
HL_TAKEOFF_WITH_VELOCITY, HL_LAND_WITH_VELOCITY, HL_SPIRAL, HL_GO_TO_2, HL_START_TRAJECTORY_2 = 9, 10, 11, 12, 13
TRAJ_LOCATION_MEM, TRAJ_TYPE_POLY4D, TRAJ_TYPE_POLY4D_COMPRESSED = 1, 0, 1
# localization (port 6)
LOC_CH_POSITION, LOC_CH_GENERIC = 0, 1
LOC_EMERGENCY_STOP, LOC_EMERGENCY_STOP_WATCHDOG, LOC_EXT_POSE, LOC_LH_PERSIST_DATA = 3, 4, 8, 11
# supervisor (port 9)
SUP_CH_INFO, SUP_CH_COMMAND = 0, 1
SUP_ARM, SUP_RECOVER, SUP_EMERGENCY_STOP, SUP_EMERGENCY_STOP_WATCHDOG, SUP_GET_STATE = 0x01, 0x02, 0x03, 0x04, 0x0C

# Kept for older callers: the log/param type ids in the first emulator.
LOG_FLOAT, LOG_UINT16 = 0x07, 0x02
PARAM_UINT8, PARAM_FLOAT = 0x08, 0x06


class Packet(NamedTuple):
    """One parsed CRTP packet: ``port`` 0..15, ``channel`` 0..3, ``data`` <= 30 bytes; ``null`` for 0xFF."""

    port: int
    channel: int
    data: bytes
    null: bool = False


def header(port: int, channel: int) -> int:
    return ((port & 0x0F) << 4) | (0x3 << 2) | (channel & 0x03)


def split_header(byte: int) -> tuple[int, int]:
    """(port, channel) of a header byte."""
    return (byte & 0xF0) >> 4, byte & 0x03


def parse(datagram: bytes) -> Packet | None:
    """The CRTP packet in one UDP datagram, or None if it cannot be one (empty, or over 31 bytes).

    Any header byte is accepted (the firmware ignores the two link bits); what the payload
    means is the port handler's business, which must check lengths itself.
    """
    if not datagram or len(datagram) > MAX_PAYLOAD + 1:
        return None
    if datagram[0] == NULL_HEADER and len(datagram) == 1:
        return Packet(LINKCTRL, 3, b"", True)
    port, channel = split_header(datagram[0])
    return Packet(port, channel, bytes(datagram[1:]))


def encode(port: int, channel: int, data: bytes) -> bytes:
    """The datagram of one packet; raises ValueError for a payload over 30 bytes."""
    if len(data) > MAX_PAYLOAD:
        raise ValueError(f"CRTP payload of {len(data)} bytes (max {MAX_PAYLOAD})")
    return bytes([header(port, channel)]) + bytes(data)
