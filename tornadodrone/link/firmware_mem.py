"""The memories an emulated Crazyflie 2.1 lists on CRTP port 4, laid out as the firmware lays them out.

cflib finds memories by type (``Memory.get_mems(type)``), reads and writes them in chunks of
at most 24 bytes, and decodes each type's layout itself; the emulator keeps each memory as
bytes and answers reads and writes. Layouts (as cflib's ``cflib/crazyflie/mem`` decodes them):

| memory | type | layout |
|---|---|---|
| EEPROM (24AA64, 8 KiB) | 0x00 | ``"0xBC"``, version 1, channel, speed, trims, radio address, checksum |
| one 1-wire memory per deck present | 0x01 | header ``0xEB``, pins, vid, pid, CRC; name, revision, CRC |
| a DeckCtrl memory per DeckCtrl deck | 0x21 | 2048 B, read-only: ``0xBCDC``, version, vid, pid, rev, name, date, sum |
| LED ring colours (12 LEDs, RGB565) | 0x10 | 24 bytes, while the LED-ring deck is present |
| LED ring timings | 0x17 | ``(time, rgb565, flags)`` quads, while the LED-ring deck is present |
| lighthouse (with the lighthouse deck) | 0x14 | a 0x100 page per base station: geometry at 0, calibration at 0x1000 |
| trajectories | 0x12 | 4096 bytes (crtp_commander_high_level.c) |
| deck memory | 0x19 | version 3 info section (8 entries of 32 bytes, two per deck), command section at 0x1000 |

The EEPROM's radio configuration is the factory one (channel 80, 2 Mbit/s, address
0xE7E7E7E7E7). Deck vids/pids are the ``.vid``/``.pid`` of the firmware's deck drivers (checked
for bcFlow2, bcZRanger2, bcLighthouse4, bcLoco (bcDWM1000), bcMultiranger, bcLedRing, bcAI,
bcActiveMarker (activeMarkerDeck.c), bcColorLedBot and bcColorLedTop (color_led_deck.c)).
The colour LED decks carry a microcontroller and are found through the DeckCtrl backend
(src/deck/backends/deck_backend_deckctrl.c), not 1-wire: each has a DeckCtrl memory instead of a
1-wire one (its firmware version, production date and serial are ours). A deck memory's name
is its driver's name, with ``:`` and the memory's id where the driver gives one
(src/deck/core/deck_memory.c: ``"bcColorLedBot:col"``).

The lighthouse memory is lighthouse_position_est.c's: base station ``i``'s geometry (origin, 3 x 3
rotation as floats, a valid byte) at ``0x100 * i``, its calibration (two sweeps of seven floats,
uid, a valid byte) at ``0x1000 + 0x100 * i``, for the firmware's default
``CONFIG_DECK_LIGHTHOUSE_MAX_N_BS`` of 4 base stations; a read or write past a base station's
struct, or of a base station beyond the 4, fails, and a geometry write clears that base
station's valid byte first (the write that ends with it sets it again).
"""

from __future__ import annotations

import struct
from binascii import crc32
from dataclasses import dataclass, field

MEM_TYPE_EEPROM, MEM_TYPE_1W, MEM_TYPE_LED, MEM_TYPE_TRAJ = 0x00, 0x01, 0x10, 0x12
MEM_TYPE_LH, MEM_TYPE_LED_TIMING, MEM_TYPE_DECK, MEM_TYPE_DECKCTRL = 0x14, 0x17, 0x19, 0x21
EEPROM_BYTES = 8192  # 24AA64 on the Crazyflie 2.x
OW_BYTES = 112  # a deck's 1-wire EEPROM (cflib's OWElement.erase writes this many)
DECKCTRL_BYTES = 2048  # a DeckCtrl deck's configuration page (deck_backend_deckctrl.c)
DECKCTRL_DECKS = ("bcColorLedBot", "bcColorLedTop")  # decks found through DeckCtrl, not 1-wire
LED_COUNT = 12
LED_TIMING_BYTES = 4 * 64
TRAJECTORY_BYTES = 4096
LH_BASE_STATIONS = 4  # CONFIG_DECK_LIGHTHOUSE_MAX_N_BS's default (the firmware's Kconfig)
LH_PAGE_BYTES, LH_CALIB_ADDRESS = 0x100, 0x1000
LH_GEO_BYTES = 52  # sizeof(baseStationGeometry_t): 12 floats and a bool, padded to 4
LH_GEO_VALID = 48  # offset of its valid byte
LH_CALIB_BYTES = 64  # sizeof(lighthouseCalibration_t): 14 floats, a uint32 uid and a bool, padded to 4
DECK_INFO_VERSION = 3
DECK_INFO_ENTRY_BYTES = 0x20
DECK_INFO_ENTRIES = 8
DECK_COMMAND_ADDRESS = 0x1000
DECK_REGION_BYTES = 0x10000000  # each deck's memory window (cflib DeckMemory.MEMORY_MAX_SIZE)
# deck driver: (vid, pid); src/deck/drivers/src/*.c
DECK_IDS = {"bcFlow2": (0xBC, 0x0F), "bcZRanger2": (0xBC, 0x0E), "bcLighthouse4": (0xBC, 0x10),
            "bcLoco": (0xBC, 0x06), "bcMultiranger": (0xBC, 0x0C), "bcLedRing": (0xBC, 0x01),
            "bcAI": (0xBC, 0x12), "bcActiveMarker": (0xBC, 0x11), "bcColorLedBot": (0xBC, 0x13),
            "bcColorLedTop": (0xBC, 0x14)}  # fmt: skip
DECK_IMAGE_BYTES = 0x10000  # what a readable deck memory holds to read back: 64 KiB of zeros (ours)
DECK_IMAGE_MAX_BYTES = 0x400000  # the most a firmware upload may write into one (ours: 4 MiB)


@dataclass(frozen=True)
class DeckMemDef:
    """A deck driver's ``DeckMemDef_t`` (src/deck/interface/deck_memory.h), as the deck memory reports it."""

    id: str | None  # shown after the driver's name and a colon
    read: bool
    write: bool = True
    upgrade: bool = True
    reset_to_fw: bool = False
    reset_to_bootloader: bool = False


# decks whose drivers declare a deck memory (a firmware to upgrade), primary then secondary:
# lighthouse.c (the FPGA bitstream), aideck.c (the ESP32 and the GAP8, write-only), color_led_deck.c
_COLOR_LED_MEM = (DeckMemDef("col", read=True, reset_to_fw=True, reset_to_bootloader=True),)
DECK_MEMORY_DEFS: dict[str, tuple[DeckMemDef, ...]] = {
    "bcLighthouse4": (DeckMemDef(None, read=True),),
    "bcAI": (DeckMemDef("esp", read=False, reset_to_bootloader=True),
             DeckMemDef("gap8", read=False, reset_to_bootloader=True)),
    "bcColorLedBot": _COLOR_LED_MEM,
    "bcColorLedTop": _COLOR_LED_MEM,
}  # fmt: skip
DECK_MEMORY_NAMES = {d: [f"{d}:{m.id}" if m.id else d for m in mems] for d, mems in DECK_MEMORY_DEFS.items()}


@dataclass
class Memory:
    """One memory: ``type_id`` as cflib names it, its bytes, and the 8-byte serial a 1-wire memory reports."""

    type_id: int
    data: bytearray
    serial: bytes = bytes(8)
    writable: bool = True
    size: int = 0  # reported size [bytes]; 0: len(data)

    def read(self, addr: int, n: int) -> bytes | None:
        """``n`` bytes from ``addr``; None outside the memory (the firmware answers EIO)."""
        if addr < 0 or addr + n > len(self.data):
            return None
        return bytes(self.data[addr : addr + n])

    def write(self, addr: int, chunk: bytes) -> bool:
        """Write ``chunk`` at ``addr``; False if read-only or outside the memory."""
        if not self.writable or addr < 0 or addr + len(chunk) > len(self.data):
            return False
        self.data[addr : addr + len(chunk)] = chunk
        return True

    @property
    def reported_size(self) -> int:
        return self.size or len(self.data)


@dataclass
class _DeckEntry:
    """One deck memory of the info section: its definition, name, base address, image and boot state."""

    mem: DeckMemDef
    name: str
    base: int
    image: bytearray = field(default_factory=lambda: bytearray(DECK_IMAGE_BYTES))
    in_bootloader: bool = False


@dataclass
class DeckMemory(Memory):
    """The deck memory (deck_memory.c, version 3): an info section of two entries per deck (its primary and
    secondary memory), a command section at ``DECK_COMMAND_ADDRESS`` with ``0x20`` bytes per entry, and each
    deck memory's window at its base address.

    Slot ``k`` counts the decks that have a deck memory (the firmware counts every deck found; cflib reads
    four decks' entries, and the emulator may carry more decks than a real stack). A readable memory reads
    back what was written into it, zeros elsewhere; a write-only one (the AI deck's) fails a read. A
    command's reset-to-bootloader bit puts a memory that supports it in its bootloader (bootloader active),
    reset-to-firmware takes it back.
    """

    entries: dict[int, _DeckEntry] = field(default_factory=dict)  # info-section index -> entry

    def read(self, addr: int, n: int) -> bytes | None:
        if 0 <= addr and addr + n <= DECK_REGION_BYTES:  # section 0: the info section, zeros past it
            info = self._info()
            return bytes(info[addr : addr + n]).ljust(n, b"\0")
        entry = self._entry_at(addr, n)
        if entry is None or not entry.mem.read:
            return None
        off = addr - entry.base
        return bytes(entry.image[off : off + n]).ljust(n, b"\0") if off + n <= DECK_IMAGE_MAX_BYTES else None

    def write(self, addr: int, chunk: bytes) -> bool:
        cmd = DECK_COMMAND_ADDRESS
        if cmd <= addr and addr + len(chunk) <= cmd + DECK_INFO_ENTRIES * 0x20:
            for k, value in enumerate(chunk):
                self._command(addr + k - cmd, value)
            return True
        entry = self._entry_at(addr, len(chunk))
        off = addr - entry.base if entry is not None else -1
        if entry is None or not entry.mem.write or off + len(chunk) > DECK_IMAGE_MAX_BYTES:
            return False
        if off + len(chunk) > len(entry.image):
            entry.image.extend(bytes(off + len(chunk) - len(entry.image)))
        entry.image[off : off + len(chunk)] = chunk
        return True

    def _entry_at(self, addr: int, n: int) -> _DeckEntry | None:
        return next((e for e in self.entries.values() if e.base <= addr and addr + n <= e.base + DECK_REGION_BYTES),
                    None)  # fmt: skip

    def _command(self, rel: int, value: int) -> None:
        """One byte of the command section; byte 4 of an entry's 0x20 is its reset bits (bit 0 to firmware,
        bit 1 to the bootloader), bytes 0-3 the new firmware's size (not needed here)."""
        entry = self.entries.get(rel // 0x20)
        if entry is None or rel % 0x20 != 4:
            return
        if value & 1 and entry.mem.reset_to_fw:
            entry.in_bootloader = False
        if value & 2 and entry.mem.reset_to_bootloader:
            entry.in_bootloader = True

    def _info(self) -> bytes:
        info = bytearray(1 + DECK_INFO_ENTRIES * DECK_INFO_ENTRY_BYTES)
        info[0] = DECK_INFO_VERSION
        for k, e in self.entries.items():
            m = e.mem
            # valid, started (a deck in its bootloader too, as color_led_deck.c reports it), read, write, upgrade,
            # (upgrade required: no), bootloader active
            bits1 = 1 | 2 | m.read << 2 | m.write << 3 | m.upgrade << 4 | e.in_bootloader << 6
            bits2 = m.reset_to_fw | m.reset_to_bootloader << 1
            # no required hash or size: the emulated deck needs no particular firmware
            entry = struct.pack("<BBLLL18s", bits1, bits2, 0, 0, e.base, e.name.encode())
            start = 1 + k * DECK_INFO_ENTRY_BYTES
            info[start : start + len(entry)] = entry
        return bytes(info)


@dataclass
class LighthouseMemory(Memory):
    """The base stations' geometry and calibration, one struct per base station, in the firmware's pages.

    ``data`` holds the geometries, then the calibrations, packed: :meth:`struct_bytes` reads one.
    """

    @staticmethod
    def _struct_start(base_station: int, calibration: bool) -> tuple[int, int]:
        """(offset in ``data``, size) of one base station's struct."""
        size = LH_CALIB_BYTES if calibration else LH_GEO_BYTES
        return (LH_BASE_STATIONS * LH_GEO_BYTES if calibration else 0) + base_station * size, size

    def _span(self, addr: int, n: int) -> tuple[int, int, bool] | None:
        """(start of the struct in ``data``, offset in it, is a geometry) of ``n`` bytes at ``addr``;
        None where the firmware refuses them."""
        calib = addr >= LH_CALIB_ADDRESS
        index, in_page = divmod(addr - LH_CALIB_ADDRESS if calib else addr, LH_PAGE_BYTES)
        start, size = self._struct_start(index, calib)
        if addr < 0 or index >= LH_BASE_STATIONS or in_page + n > size:
            return None
        return start, in_page, not calib

    def read(self, addr: int, n: int) -> bytes | None:
        span = self._span(addr, n)
        return None if span is None else bytes(self.data[span[0] + span[1] : span[0] + span[1] + n])

    def write(self, addr: int, chunk: bytes) -> bool:
        span = self._span(addr, len(chunk))
        if span is None:
            return False
        start, offset, geometry = span
        if geometry:  # a write is probably part of one; the one that ends with the valid byte sets it again
            self.data[start + LH_GEO_VALID] = 0
        self.data[start + offset : start + offset + len(chunk)] = chunk
        return True

    def struct_bytes(self, base_station: int, calibration: bool) -> bytes:
        """One base station's geometry or calibration struct, as the firmware stores it."""
        start, size = self._struct_start(base_station, calibration)
        return bytes(self.data[start : start + size])

    def set_struct(self, base_station: int, calibration: bool, raw: bytes) -> None:
        """Set one base station's struct (from storage); ValueError if ``raw`` is not its size."""
        start, size = self._struct_start(base_station, calibration)
        if len(raw) != size:
            raise ValueError(f"lighthouse {'calibration' if calibration else 'geometry'} {base_station}: "
                             f"{len(raw)} bytes, not {size}")  # fmt: skip
        self.data[start : start + size] = raw


def lighthouse_memory() -> LighthouseMemory:
    """Every base station's geometry and calibration invalid (zeros), as a Crazyflie with nothing stored starts."""
    return LighthouseMemory(MEM_TYPE_LH, bytearray(LH_BASE_STATIONS * (LH_GEO_BYTES + LH_CALIB_BYTES)),
                            size=LH_CALIB_ADDRESS + LH_BASE_STATIONS * LH_CALIB_BYTES)  # fmt: skip


def eeprom_image(channel: int = 80, speed: int = 2, pitch_trim: float = 0.0, roll_trim: float = 0.0,
                 address: int = 0xE7E7E7E7E7) -> bytearray:  # fmt: skip
    """The EEPROM with a version-1 configuration block and its checksum, the rest erased (0xFF)."""
    block = b"0xBC" + struct.pack("<BBBffBI", 1, channel, speed, pitch_trim, roll_trim, address >> 32,
                                  address & 0xFFFFFFFF)  # fmt: skip
    block += bytes([sum(block) % 256])
    return bytearray(block + b"\xff" * (EEPROM_BYTES - len(block)))


def ow_image(name: str, vid: int, pid: int, revision: str = "A") -> bytearray:
    """A deck's 1-wire EEPROM: header with CRC, board name and revision elements with CRC, the rest erased."""
    header = struct.pack("<BIBB", 0xEB, 0, vid, pid)
    header += bytes([crc32(header) & 0xFF])
    elements = b""
    for key, text in ((1, name), (2, revision)):
        elements += bytes([key, len(text)]) + text.encode("latin-1")
    body = bytes([0, len(elements)]) + elements
    body += bytes([crc32(body) & 0xFF])
    image = header + body
    return bytearray(image + b"\xff" * (OW_BYTES - len(image)))


def deckctrl_image(name: str, vid: int, pid: int, revision: str = "A") -> bytearray:
    """A DeckCtrl deck's configuration page: its 32-byte info block (bytes summing to 0 mod 256), then erased."""
    info = bytearray(32)
    info[0:7] = bytes([0xBC, 0xDC, 1, 0, vid, pid, ord(revision)])  # magic (big-endian), firmware 1.0 (ours)
    text = name.encode("latin-1")[:14]
    info[7 : 7 + len(text)] = text  # 15 bytes, NUL-terminated
    info[0x16:0x19] = bytes([25, 6, 1])  # production date 2025-06-01 (ours; the firmware refuses a zero date)
    info[31] = -sum(info[:31]) & 0xFF
    return info + b"\xff" * (DECKCTRL_BYTES - len(info))


def deck_memory(decks: tuple[str, ...]) -> DeckMemory:
    """The deck memory of the present decks that have one, laid out as deck_memory.c lays it out."""
    entries = {}
    for slot, deck in enumerate(d for d in decks if d in DECK_MEMORY_DEFS):
        for sel, (mem, name) in enumerate(zip(DECK_MEMORY_DEFS[deck], DECK_MEMORY_NAMES[deck], strict=True)):
            # the region deck_memory.c's read and write handlers map to this memory: 2 * deck + 1 + secondary (its
            # info section reports deck + 1 + secondary, the same for the first deck, overlapping for later ones)
            entries[2 * slot + sel] = _DeckEntry(mem, name, (2 * slot + 1 + sel) * DECK_REGION_BYTES)
    return DeckMemory(MEM_TYPE_DECK, bytearray(), size=DECK_REGION_BYTES * (1 + DECK_INFO_ENTRIES),
                      entries=entries)  # fmt: skip


def memory_of(memories: list[Memory], type_id: int) -> Memory:
    """The first memory of ``type_id`` (each list :func:`build_memories` makes has an EEPROM and a trajectory one)."""
    return next(m for m in memories if m.type_id == type_id)


def build_memories(decks: tuple[str, ...], eeprom: bytearray | None = None) -> list[Memory]:
    """The memory list in the firmware's order: EEPROM, the decks' 1-wire then DeckCtrl memories, LED ring,
    lighthouse, trajectories, decks."""
    mems = [Memory(MEM_TYPE_EEPROM, eeprom if eeprom is not None else eeprom_image())]
    for k, deck in enumerate(d for d in decks if d not in DECKCTRL_DECKS):
        vid, pid = DECK_IDS[deck]
        serial = bytes([0x2D, *(k + 1).to_bytes(6, "little"), 0x00])  # family 0x2D: DS28E05 1-wire EEPROM
        mems.append(Memory(MEM_TYPE_1W, ow_image(deck, vid, pid), serial=serial))
    for k, deck in enumerate(d for d in decks if d in DECKCTRL_DECKS):
        serial = bytes([0xDC, *(k + 1).to_bytes(11, "little")])  # the deck MCU's 12-byte id (ours)
        mems.append(Memory(MEM_TYPE_DECKCTRL, deckctrl_image(deck, *DECK_IDS[deck]), serial=serial, writable=False))
    if "bcLedRing" in decks:
        mems.append(Memory(MEM_TYPE_LED, bytearray(2 * LED_COUNT)))
        mems.append(Memory(MEM_TYPE_LED_TIMING, bytearray(LED_TIMING_BYTES)))
    if "bcLighthouse4" in decks:
        mems.append(lighthouse_memory())
    mems.append(Memory(MEM_TYPE_TRAJ, bytearray(TRAJECTORY_BYTES)))
    mems.append(deck_memory(decks))
    return mems
