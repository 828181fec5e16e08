"""A Crazyflie emulator speaking CRTP over UDP, so that unmodified cflib programs fly a simulated drone.

It flies a one-drone numpy :class:`~tornadodrone.env.world.World` in real time (120 Hz) and
answers cflib as the firmware does:

- **Link**: protocol version 12, link echo, the ``Bitcraze Crazyflie`` source string, console
  text (a banner on connect, a line per watchdog or refusal).
- **Log**: the TOC of :mod:`~tornadodrone.link.firmware_toc` (firmware names and storage
  types); blocks of any cflib type, FP16 included, each value converted to the requested type.
- **Params**: read, write, set-by-name, extended type (persistent flag), persistent store /
  get-state / clear, default value, with the firmware's error replies; gain params feed the
  onboard ``crazyflie-pid`` cascade.
- **Memory**: those of :mod:`~tornadodrone.link.firmware_mem` (EEPROM, the decks' 1-wire and
  DeckCtrl memories, LED ring, lighthouse, trajectories, deck memory); the EEPROM, stored params
  and the lighthouse geometry and calibration stored (the localization port's
  ``LH_PERSIST_DATA``) persist in a state file when given one.
- **Commander**: the setpoints of :mod:`~tornadodrone.link.firmware_commander`; high level
  take-off, land, go_to (relative and absolute), stop, define and start poly4d trajectories
  (uncompressed and compressed).

The state estimate (``stateEstimate``, ``kalman.state*``) is the world's onboard estimate when
its realism flies one (``onboard_estimator``: the Kalman filter the controller flies on), else
the true state, in the world frame, as an absolute positioning system (mocap, lighthouse) gives;
``kalman.initial*`` and ``kalman.resetEstimation`` are accepted and stored, and the variances
read as converged. ``pm.vbat`` sags with the rotors' load and the discharge of the realism's
battery terms (:func:`~tornadodrone.env.onboard.battery_voltage`), from 4.1 V at power-on.

Firmware behaviour:

| rule | here |
|---|---|
| motors spin only when armed | armed at power-on (``auto_arm``, a Crazyflie 2.x) or by the supervisor |
| low-level setpoints silent 0.5 s / 2 s (commander.c watchdog) | hold position / motors off |
| an emergency stop, the setpoint watchdog's cut or a disarm in flight (supervisor.c) | locked until a reboot |
| the nRF's power commands (cflib ``PowerSwitch``) | STM off; on or reset: the power-on state |
| high-level flight whose client vanished (port unreachable) | the plan flies on and the drone hovers at its end |
| non-finite numbers in a setpoint or command | rejected, counted in ``rejected``, not applied |
| one active link | the first client owns it; others' datagrams wait ``NEWCOMER_WAIT_S``, then count as ``foreign`` |
| targets beyond ``arena_m`` | clipped, with a console line |
| a late tick | caught up back to back; beyond ``MAX_CATCH_UP_S`` the world skips ahead, said on the console |
| garbage (empty, over 31 bytes, short or unparsable payloads) | dropped, counted in ``garbage``; never fatal |
| a motors-off drone at rest on the floor | stays put (the moving pad does not shove it) |

A second client gets no answer while the link is held, so cflib's connect fails after its
timeout, as with a radio link in use. The link frees when the kernel reports its client's port
unreachable (the client exited: our null packets every 0.1 s, and a probe as soon as a newcomer
speaks, find out), or, for a newcomer, when it has been silent 1 s with the motors off and no log
block running. A client on another host that dies without an ICMP reply keeps the link until
then. Replies leave in order at ``LINK_PACKETS_PER_S`` (see :meth:`CrazyflieEmulator._tx_loop`).

Faults to inject (:class:`Faults`): go silent, close the port, low battery, drop packets.
"""

from __future__ import annotations

import json
import math
import os
import queue
import socket
import struct
import sys
import threading
import time
import zlib
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from tornadodrone import jsonfile
from tornadodrone.env import crazyflie as cf
from tornadodrone.env.world import World, quat_to_rpy, rot_to_quat
from tornadodrone.link import crtp
from tornadodrone.link import firmware_commander as fc
from tornadodrone.link import firmware_mem as fm
from tornadodrone.link import firmware_toc as toc
from tornadodrone.profiles import EnvConfig

LEVEL_AFTER_S = 0.5  # firmware commander.c COMMANDER_WDT_TIMEOUT_STABILIZE
CUT_AFTER_S = 2.0  # firmware commander.c COMMANDER_WDT_TIMEOUT_SHUTDOWN
ESTOP_WATCHDOG_S = 1.0  # firmware supervisor.c DEFAULT_EMERGENCY_STOP_WATCHDOG_TIMEOUT
IS_FLYING_HYSTERESIS_S = 2.0  # supervisor.c IS_FLYING_HYSTERESIS_THRESHOLD: "flying" until 2 s after the thrust
EMULATOR_HZ = 120  # physics advances in 1/120 s chunks; log blocks go out at up to this rate
MAX_CATCH_UP_S = 0.25  # ticks this late are caught up back to back; later, the world skips ahead
MAX_TRAJECTORIES = 10  # firmware NUM_TRAJECTORY_DEFINITIONS
LINK_FREE_AFTER_S = 1.0  # a silent link with the motors off may be taken over after this
PING_PERIOD_S = 0.1  # null packets to the client, so that a vanished client is noticed
VELOCITY_LEAD_S = 0.3  # a velocity command leads the position target by at most this much travel
FLOOR_REST_Z_M = cf.COLLISION_HEIGHT_M / 2
# errno values the firmware replies with
ENOENT, EIO, E2BIG, ENOEXEC, ENOMEM, EACCES, EEXIST, EINVAL = 2, 5, 7, 8, 12, 13, 17, 22
IP_RECVERR = 11  # linux/in.h; Python's socket module does not export it
SO_RCVBUFFORCE = 33  # linux/socket.h: a receive buffer beyond rmem_max, where the process may (root)
RX_BUFFER_BYTES = 4 << 20  # holds a burst of several thousand datagrams while a tick holds the lock
NEWCOMER_WAIT_S = 2.0  # a newcomer's datagrams wait this long for the link to free, then count as foreign
LINK_PACKETS_PER_S = 2000  # downlink pace: about a Crazyradio 2M link, and a rate cflib's receive thread keeps up with
LINK_BURST = 32  # packets that may leave back to back before the pace applies
TX_QUEUE = 2048  # packets waiting to go out; beyond it a packet is dropped (counted in tx_dropped), as a full
# firmware CRTP queue drops it
NEWCOMER_QUEUE = 4096  # at most this many waiting datagrams; beyond it they count as foreign at once
# Telemetry noise of a real Crazyflie 2.1, per 100 Hz log sample: the white part (std of first
# differences / sqrt 2, median over NanoBench's 21 flights in shared/data/nanobench) at rest and
# with the motors on (rotor vibration). The state estimate needs none: the world's onboard
# Kalman filter gives it.
ACC_NOISE_G = {False: 0.0007, True: 0.012}  # accelerometer [g]
GYRO_NOISE_RAD_S = {False: 0.0015, True: 0.041}  # gyro [rad/s]
ATTITUDE_NOISE_DEG = 0.0005  # attitude estimate at rest [deg]
COLOR_LED_DECK_TEMP_C = 25  # colorLed*.deckTemp of a present deck [deg C]: room temperature, ours
VBAT_NOISE_V = 0.006  # pm.vbat [V]
# Kept for callers of the first emulator.
LOG_VARS = [(v.group, v.name) for v in toc.LOG_TOC]
PARAMS = [(p.group, p.name, p.type_id, p.default) for p in toc.PARAM_TOC]


@dataclass
class Faults:
    """Faults the emulator injects, each from ``*_after_s`` seconds after start (None: never)."""

    silent_after_s: float | None = None  # stop answering and streaming (link alive, peer mute)
    close_after_s: float | None = None  # close the UDP port
    low_battery: bool = False  # report 3.6 V
    drop_prob: float = 0.0  # drop this fraction of incoming packets


@dataclass
class Counters:
    """What the emulator has seen since it started."""

    received: int = 0  # datagrams received, from anyone
    packets: int = 0  # datagrams handled from the active client (malformed ones included)
    garbage: int = 0  # datagrams dropped as malformed (unparsable, or a payload its handler rejects)
    rejected: int = 0  # setpoints/commands rejected for non-finite numbers or bad arguments
    foreign: int = 0  # datagrams from a client other than the active one
    links: int = 0  # clients that have held the link
    sent: int = 0  # datagrams sent
    tx_dropped: int = 0  # datagrams not sent because the downlink queue was full
    resets: int = 0  # world state went non-finite and the drone was put back on the floor
    late_s: float = 0.0  # wall-clock time the world skipped because it fell too far behind


@dataclass
class _LogBlock:
    vars: list[tuple[int, int]] = field(default_factory=list)  # (TOC index, log type id to send as)
    period_s: float | None = None
    next_s: float = 0.0

    def size(self) -> int:
        return sum(struct.calcsize(toc.LOG_FORMATS[t]) for _, t in self.vars)


def _toc_crc(entries: list[tuple[int, str, str]]) -> int:
    return zlib.crc32("".join(f"{t}{g}.{n};" for t, g, n in entries).encode())


def _pack_value(type_id: int, value: float, formats: dict[int, str]) -> bytes:
    fmt = formats[type_id]
    if fmt in ("<f", "<e"):
        v = float(value)
        return struct.pack(fmt, max(-65504.0, min(65504.0, v)) if fmt == "<e" and math.isfinite(v) else v)
    lo, hi = {"B": (0, 255), "H": (0, 65535), "I": (0, 2**32 - 1), "b": (-128, 127), "h": (-32768, 32767),
              "i": (-(2**31), 2**31 - 1)}[fmt[1]]  # fmt: skip
    v = int(round(value)) if math.isfinite(value) else 0
    return struct.pack(fmt, min(hi, max(lo, v)))


def _stored_param(name: str, value: object) -> tuple[int, float]:
    """A stored param of a state file as (TOC index, value): a known param and a finite number its type holds
    (KeyError, TypeError or ValueError naming it else)."""
    index = toc.param_index(*name.split(".", 1))
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"stored param {name}: {value!r} is not a finite number")
    param = toc.PARAM_TOC[index]
    fmt = toc.PARAM_FORMATS[param.type_id]
    if fmt in ("<f", "<e"):
        if abs(value) > (3.4028234e38 if fmt == "<f" else 65504.0):
            raise ValueError(f"stored param {name}: {value!r} does not fit its {fmt[1]} type")
    elif value != int(value) or struct.unpack(fmt, _pack_value(param.type_id, value, toc.PARAM_FORMATS))[0] != value:
        raise ValueError(f"stored param {name}: {value!r} is not a whole number its type holds")
    return index, float(value)


RANGER_MAX_M = 4.0  # the VL53L1x's reach in long-distance mode (ST's datasheet)
RANGER_NO_TARGET_MM = 32767  # what multiranger.c logs for a measurement its filter rejects (nothing in reach)
# the multi-ranger's sensors along the body axes: front +x, back -x, left +y, right -y, up +z
RANGER_AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], dtype=float)


def room_ranges_mm(pos_m: np.ndarray, quat_xyzw: np.ndarray, room_m: tuple[float, float, float] | None) -> np.ndarray:
    """What the multi-ranger's five sensors read [mm] in a room: (5,) front, back, left, right, up.

    ``room_m`` is (width x, depth y, height z) of a box centred on the origin above the floor; each
    sensor's ray, turned with the drone, runs to the first wall, floor or ceiling. Beyond
    ``RANGER_MAX_M``, or with no room, a sensor reads ``RANGER_NO_TARGET_MM``.
    """
    out = np.full(len(RANGER_AXES), float(RANGER_NO_TARGET_MM))
    if room_m is None:
        return out
    lo = np.array([-room_m[0] / 2, -room_m[1] / 2, 0.0])
    hi = np.array([room_m[0] / 2, room_m[1] / 2, room_m[2]])
    p = np.clip(pos_m, lo, hi)  # a drone that flew through a wall sees it from there
    rays = Rotation.from_quat(quat_xyzw).apply(RANGER_AXES)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(rays > 1e-9, (hi - p) / rays, np.where(rays < -1e-9, (lo - p) / rays, np.inf))
    dist_m = t.min(axis=1)
    return np.where(dist_m <= RANGER_MAX_M, dist_m * 1000.0, out)


def _is_power_command(pk: crtp.Packet) -> bool:
    """A power command to the nRF: link-control port, bootloader channel, target ``NRF_POWER`` and a command."""
    return pk.port == crtp.LINKCTRL and pk.channel == crtp.LINK_BOOTLOADER and len(pk.data) > 1 \
        and pk.data[0] == crtp.NRF_POWER  # fmt: skip


def _grow_receive_buffer(sock: socket.socket) -> None:
    """A receive buffer that holds cflib's 1000-echo link test; the kernel caps it at rmem_max unless forced."""
    for opt in (SO_RCVBUFFORCE, socket.SO_RCVBUF):
        try:
            sock.setsockopt(socket.SOL_SOCKET, opt, RX_BUFFER_BYTES)
            return
        except OSError:
            continue


def refused_addresses(sock: socket.socket) -> set[tuple[str, int]]:
    """Drain the socket's error queue (``IP_RECVERR``): the addresses that answered port-unreachable."""
    gone = set()
    for _ in range(64):
        try:
            _, _, _, addr = sock.recvmsg(64, 512, socket.MSG_ERRQUEUE | socket.MSG_DONTWAIT)
        except (OSError, AttributeError):
            break
        gone.add(tuple(addr[:2]))
    return gone


def send_past_refusals(sock: socket.socket, datagram: bytes, addr: tuple[str, int]) -> set[tuple[str, int]]:
    """Send one datagram; return the addresses found gone on the way (``addr`` among them if it is gone).

    With ``IP_RECVERR`` a port-unreachable earned by an earlier datagram is reported by the
    socket's next call, and that call sends nothing. Unless the refusal names ``addr`` itself,
    the datagram is sent again, so that a departed client's replies cost the next client none.
    """
    gone: set[tuple[str, int]] = set()
    for _ in range(4):  # each refusal drains the queue; a few cover refusals that arrive in between
        try:
            sock.sendto(datagram, addr)
            return gone
        except ConnectionRefusedError:
            gone |= refused_addresses(sock)
            if tuple(addr) in gone:
                return gone
        except OSError:
            return gone
    return gone


class CrazyflieEmulator:
    """Emulated Crazyflie on ``udp://host:port`` flying a one-drone World in real time.

    Args:
        env: the world (pad motion, wind, realism) and onboard controller (``env.controller``)
            the drone flies in; ``env.physics_hz`` must be a multiple of 120.
        host, port: where the UDP link listens.
        drone_start_m: where the drone sits on the floor before take-off (x, y) [m].
        seed: episode seed of the world (pad path, wind).
        faults: faults to inject.
        decks: deck drivers reported present (``deck.<name>`` = 1), e.g. ``("bcFlow2",)``.
        on_event: called with each console line the emulator prints (status display).
        trace: keep ``(t_s, pos (3,) [m], motors)`` of every tick in :attr:`trace` (tests, plots).
        auto_arm: armed from power-on, as a Crazyflie 2.x whose firmware is built without
            ``CONFIG_MOTORS_REQUIRE_ARMING`` (src/modules/src/supervisor.c, Kconfig); an arming
            request, a disarm or an emergency stop still count.
        arena_m: setpoints beyond +-x, +-y [m] or above z [m] are clipped there, with a console line.
        room_m: a room (width x, depth y, height z [m], centred on the origin) whose walls the multi-ranger
            deck measures (:func:`room_ranges_mm`); seen, not felt: the drone flies through them. None: open space.
        state_path: a JSON file holding what the firmware keeps in its EEPROM (the EEPROM image,
            the persistent params and the lighthouse geometry and calibration stored): read at
            start if it exists, rewritten on every change, so a restarted emulator comes back as
            a power-cycled Crazyflie does.
    """

    def __init__(
        self,
        env: EnvConfig,
        host: str = "127.0.0.1",
        port: int = 19850,
        drone_start_m: tuple[float, float] = (-1.0, 0.0),
        seed: int = 0,
        faults: Faults | None = None,
        decks: tuple[str, ...] = (),
        on_event: Callable[[str], None] | None = None,
        trace: bool = False,
        auto_arm: bool = True,
        state_path: str | Path | None = None,
        arena_m: tuple[float, float, float] = (10.0, 10.0, 5.0),
        room_m: tuple[float, float, float] | None = None,
    ) -> None:
        unknown = [d for d in decks if d not in toc.DECKS]
        if unknown:
            raise ValueError(f"deck {unknown[0]!r}: known decks are {', '.join(toc.DECKS)}")
        self.controller = env.controller  # the env's onboard controller (profiles.with_controller picks it)
        self.env = env.model_copy(update={"policy_hz": EMULATOR_HZ})
        self.addr = (host, port)
        self.arena_m = np.array(arena_m, dtype=float)
        self.room_m = room_m
        self._clip_said_s = -math.inf
        self.faults = faults or Faults()
        self.on_event = on_event
        self.drone_start_m = drone_start_m
        World(self.env, n=1).step(np.zeros((1, 3)))  # compile the kernel before the real-time threads start
        self.world = World(self.env, n=1, cut_motors=False)
        self.world.reset(seeds=np.array([seed], dtype=np.uint64))
        self.lock = threading.RLock()
        self.changed = threading.Condition(self.lock)
        self.counters = Counters()
        self.auto_arm = auto_arm
        self.decks = tuple(decks)
        self.state_path = Path(state_path) if state_path is not None else None
        eeprom, self.stored, self.lighthouse_stored = self._load_state()  # stored: persistent param values
        self._gains_at_power_on = self.world.params  # the gains the world flies before any param write
        self.last_rx_s = 0.0
        self.link_lost = False
        self._vanished_noted = False  # the console has said the client vanished
        self.battery_start_v = self.battery_v = 3.6 if self.faults.low_battery else 4.1
        self._battery_used_s, self._battery_t = 0.0, None  # load-seconds drawn; last update [s]
        self.peer: tuple[str, int] | None = None
        self.setpoints_received = 0
        self.reboots = 0  # power cycles and resets through the power switch
        self.ticks = 0  # emulator ticks run (1 / EMULATOR_HZ of world time each)
        self._acc_world = np.zeros(3)  # the drone's acceleration over the last tick [m/s^2, world]
        self.console: list[str] = []  # every console line printed
        self.events: list[tuple[float, str]] = []  # (emulator time [s], console line)
        self.trace: deque[tuple[float, np.ndarray, bool]] | None = deque(maxlen=EMULATOR_HZ * 900) if trace else None
        self._boot(eeprom)
        self._rng = np.random.default_rng(seed)
        self._telemetry_rng = np.random.default_rng([seed, 1])  # the sim thread's own stream
        self._stop = threading.Event()
        self._t0 = time.monotonic()
        self._last_ping_s = 0.0
        self._waiting: deque[tuple[float, crtp.Packet, tuple[str, int]]] = deque()  # (arrival [s], packet, peer)
        self._probed_s = -1.0
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        _grow_receive_buffer(self.sock)
        self.sock.bind(self.addr)
        self.addr = self.sock.getsockname()[:2]  # port 0: the one the OS picked
        if sys.platform.startswith("linux"):  # a vanished client's ICMP port-unreachable reaches us
            self.sock.setsockopt(socket.IPPROTO_IP, IP_RECVERR, 1)
        self.sock.settimeout(0.02)
        self._tx: queue.Queue[tuple[bytes, tuple[str, int]]] = queue.Queue(maxsize=TX_QUEUE)
        self._threads = [threading.Thread(target=self._rx_loop, daemon=True, name="emu-rx"),
                         threading.Thread(target=self._tx_loop, daemon=True, name="emu-tx"),
                         threading.Thread(target=self._sim_loop, daemon=True, name="emu-sim")]  # fmt: skip

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> CrazyflieEmulator:
        self._t0 = time.monotonic()
        for t in self._threads:
            t.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        for t in self._threads:
            if t.is_alive():
                t.join(timeout=1.0)
        self.sock.close()

    def __enter__(self) -> CrazyflieEmulator:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    @property
    def uri(self) -> str:
        return f"udp://{self.addr[0]}:{self.addr[1]}"

    def now(self) -> float:
        return time.monotonic() - self._t0

    def _fault(self, after: float | None) -> bool:
        return after is not None and self.now() >= after

    def wait_for(self, predicate: Callable[[CrazyflieEmulator], bool], timeout_s: float) -> bool:
        """Block until ``predicate(self)`` holds (checked on every state change and tick); False on timeout."""
        with self.changed:
            return self.changed.wait_for(lambda: predicate(self), timeout=timeout_s)

    def flight_state(self) -> str:
        """One word: off (the STM powered down) | locked | disarmed | armed | flying-<mode> | landing."""
        if not self.powered:
            return "off"
        if self.locked:
            return "locked"
        if self.motors:
            if self.hl_plan is not None and self.hl_plan.land:
                return "landing"
            return f"flying-{self.mode}"
        return "armed" if self.armed else "disarmed"

    def status_line(self) -> str:
        """One line: client, flight state, position, counters."""
        with self.lock:
            c, p = self.counters, self.world.pos[0]
            client = f"{self.peer[0]}:{self.peer[1]}" if self.peer else "none"
            return (f"client {client} | {self.flight_state()} | pos {p[0]:+.2f} {p[1]:+.2f} {p[2]:+.2f} m | "
                    f"packets {c.packets} | garbage {c.garbage} | rejected {c.rejected} | "
                    f"foreign {c.foreign}")  # fmt: skip

    # ------------------------------------------------------------------ power-on
    def _boot(self, eeprom: bytearray | None) -> None:
        """The firmware's state at power-on, with what its EEPROM holds applied (stored params, lighthouse
        structs): disarmed (armed with ``auto_arm``), unlocked, motors off, no log blocks, trajectories or
        plan, the high-level commander free, and the drone on the floor below where it is."""
        self.powered = True
        self.armed = self.auto_arm
        # supervisor.c: an emergency stop, a setpoint watchdog cut or a disarm in flight locks the drone
        # until a reboot (its state machine has no way out of Locked)
        self.locked = False
        self.estop_watchdog_s: float | None = None  # last emergency-stop watchdog notification [s]
        self.motors = False
        self.mode = "idle"  # idle | low | velocity | attitude | level | hl
        self.target = np.zeros(3)
        self.target_yaw_rad = 0.0
        self.command_vel = np.zeros(3)  # velocity command [m/s, world] in velocity/attitude modes
        self.command_acc = np.zeros(3)
        self.command_z: float | None = None
        self.command_yawrate = 0.0
        self.z_from_thrust = False  # levelled out of an attitude setpoint: its thrust still sets z
        # commander.c: a low-level setpoint (priority CRTP) outranks the high-level commander's (HIGHLEVEL)
        # until a notify-setpoint-stop relaxes the priority; the high-level commands meanwhile change nothing
        self.low_level_priority = False
        self._hl_ignored_said = False  # the console has said a high-level command was ignored
        self.hl_plan: fc.Plan | None = None
        self.hl_traj: tuple[fc.Trajectory | fc.CompressedTrajectory, float, float, np.ndarray, float, bool] | None
        self.hl_traj = None
        self.hl_ends_s = -math.inf  # when the last plan or trajectory ends (none yet: finished, as planner.c says)
        self.last_thrust_s = -math.inf  # when the motors last ran
        self.trajectories: dict[int, fc.Trajectory | fc.CompressedTrajectory] = {}
        self.memories = fm.build_memories(self.decks, eeprom)
        self.lighthouse_mem = next((m for m in self.memories if isinstance(m, fm.LighthouseMemory)), None)
        if self.lighthouse_mem is not None:  # at boot the firmware reads what it stored into the lighthouse memory
            for kind, structs in self.lighthouse_stored.items():
                for bs, raw in structs.items():
                    self.lighthouse_mem.set_struct(bs, kind == "calib", raw)
        self.traj_memory = fm.memory_of(self.memories, fm.MEM_TYPE_TRAJ).data
        self.eeprom = fm.memory_of(self.memories, fm.MEM_TYPE_EEPROM).data
        self.last_setpoint_s = 0.0
        self.last_extpose_s: float | None = None
        self.extpose: tuple[float, ...] | None = None
        self.params = {i: p.default for i, p in enumerate(toc.PARAM_TOC)}
        for d in self.decks:
            self.params[toc.param_index("deck", d)] = 1
        self.world.params = self._gains_at_power_on
        self.blocks: dict[int, _LogBlock] = {}
        for idx, value in self.stored.items():  # the firmware applies stored values at power-on
            self._set_param(idx, value)
        self._place_on_floor()

    def _power(self, cmd: int, args: bytes, reply_to: tuple[str, int] | None = None) -> None:
        """A power command to the nRF (cflib's ``PowerSwitch``): the STM powered down, booted or reset.

        The nRF acknowledges each one (a null packet here, as cflib's link drivers wait for a packet),
        to ``reply_to`` when it is not the active client (default: the active client).
        A power-off of the whole platform powers the STM down; the emulated nRF stays up, so a later
        power-on boots it (a real one would need its button). A reset into the bootloader is not
        emulated: the firmware stays as it is.
        """
        if cmd in (crtp.POWER_ALL_OFF, crtp.POWER_STM_OFF) and self.powered:
            self._cut("powered down")
            self.powered, self.blocks = False, {}
            self._print("SYS: STM powered down")
        elif (cmd == crtp.POWER_STM_ON and not self.powered) or (cmd == crtp.POWER_RESET and args[:1] == b"\x01"):
            self._cut("reboot")
            self.drone_start_m = (float(self.world.pos[0, 0]), float(self.world.pos[0, 1]))
            self._boot(bytearray(self.eeprom))
            self.reboots += 1
            self._print("SYS: rebooted")
        elif cmd == crtp.POWER_RESET:
            self._print("SYS: no bootloader emulated; the firmware keeps running")
        if reply_to is None or reply_to == self.peer:
            self._send(crtp.LINKCTRL, crtp.LINK_BOOTLOADER, b"")
        else:
            self._send_to(bytes([crtp.header(crtp.LINKCTRL, crtp.LINK_BOOTLOADER)]), reply_to)

    # ------------------------------------------------------------------ persistent state
    def _load_state(self) -> tuple[bytearray | None, dict[int, float], dict[str, dict[int, bytes]]]:
        """The EEPROM image, stored params and stored lighthouse structs (``{"geo"|"calib": {base station:
        bytes}}``) of ``state_path``; (None, {}, empty) without one; ValueError if unreadable."""
        path = self.state_path
        lighthouse: dict[str, dict[int, bytes]] = {"geo": {}, "calib": {}}
        if path is None:
            return None, {}, lighthouse
        if not path.parent.is_dir():  # else a store would be told it succeeded, and lost
            raise ValueError(f"{path}: its folder {path.parent} does not exist")
        if not os.access(path.parent, os.W_OK):
            raise ValueError(f"{path}: its folder {path.parent} is not writable: nothing stored could be kept")
        if not path.exists():
            return None, {}, lighthouse
        if not path.is_file():  # a pipe would block the read
            raise ValueError(f"{path}: not an emulator state file (not a regular file)")
        try:
            raw = jsonfile.loads(path.read_text())
            eeprom = bytearray.fromhex(raw["eeprom"])
            stored = dict(_stored_param(name, v) for name, v in raw["stored_params"].items())
            for kind, size in (("geo", fm.LH_GEO_BYTES), ("calib", fm.LH_CALIB_BYTES)):
                for bs, text in raw.get("lighthouse", {}).get(kind, {}).items():  # a state file may predate it
                    struct_bytes = bytes.fromhex(text)
                    if not 0 <= int(bs) < fm.LH_BASE_STATIONS or len(struct_bytes) != size:
                        raise ValueError(f"lighthouse {kind} {bs!r}: not a base station's {size} bytes")
                    lighthouse[kind][int(bs)] = struct_bytes
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
            raise ValueError(f"{path}: not an emulator state file ({type(exc).__name__}: {exc})") from None
        if len(eeprom) != fm.EEPROM_BYTES:
            raise ValueError(f"{path}: eeprom holds {len(eeprom)} bytes, not {fm.EEPROM_BYTES}")
        return eeprom, stored, lighthouse

    def _save_state(self) -> None:
        if self.state_path is None:
            return
        names = {f"{toc.PARAM_TOC[i].group}.{toc.PARAM_TOC[i].name}": v for i, v in self.stored.items()}
        tmp = self.state_path.with_name(self.state_path.name + ".tmp")
        try:
            lighthouse = {kind: {str(bs): raw.hex() for bs, raw in structs.items()}
                          for kind, structs in self.lighthouse_stored.items()}  # fmt: skip
            state = {"eeprom": self.eeprom.hex(), "stored_params": names, "lighthouse": lighthouse}
            tmp.write_text(json.dumps(state, indent=1))
            os.replace(tmp, self.state_path)
        except OSError as exc:  # the write still holds until the emulator stops; a restart will not see it
            self._print(f"SYS: cannot save the state to {self.state_path} ({exc.strerror or exc})")

    # ------------------------------------------------------------------ wire
    def _send(self, port: int, channel: int, data: bytes) -> None:
        """Queue one packet to the active client; the downlink thread sends it at the link's pace."""
        if self.peer is None or self._fault(self.faults.silent_after_s) or self._fault(self.faults.close_after_s):
            return
        try:
            self._tx.put_nowait((bytes([crtp.header(port, channel)]) + data, self.peer))
        except queue.Full:
            self.counters.tx_dropped += 1

    def _tx_loop(self) -> None:
        """Send queued packets in order, at most ``LINK_PACKETS_PER_S`` after a burst of ``LINK_BURST``.

        UDP has no flow control: sent as fast as the CPU allows, a burst of replies overruns the
        client's socket buffer while its receive thread waits for the GIL, and cflib then waits
        forever for the packets the kernel dropped. A radio link paces them.
        """
        gap_s = 1.0 / LINK_PACKETS_PER_S
        next_s = time.monotonic()
        while not self._stop.is_set():
            try:
                datagram, peer = self._tx.get(timeout=0.05)
            except queue.Empty:
                continue
            if peer != self.peer:
                continue  # a reply to a client that has left would only earn a port-unreachable
            now = time.monotonic()
            if next_s > now:
                time.sleep(next_s - now)
            next_s = max(next_s, now - LINK_BURST * gap_s) + gap_s
            if self._fault(self.faults.close_after_s):
                continue
            if self._send_to(datagram, peer):
                self.counters.sent += 1

    def _print(self, text: str) -> None:
        """Console text to the client (port 0, 30-byte chunks) and to ``on_event``."""
        self.console.append(text)
        self.events.append((self.now(), text))
        if self.on_event:
            self.on_event(text)
        raw = (text + "\n").encode()
        for k in range(0, len(raw), crtp.MAX_PAYLOAD):
            self._send(crtp.CONSOLE, 0, raw[k : k + crtp.MAX_PAYLOAD])

    def _rx_loop(self) -> None:
        while not self._stop.is_set():
            if self._fault(self.faults.close_after_s):
                self.sock.close()
                return
            try:
                data, peer = self.sock.recvfrom(512)
            except TimeoutError:
                continue
            except ConnectionRefusedError:
                self._clients_gone(refused_addresses(self.sock))
                continue
            except OSError:
                if self._stop.is_set() or self.sock.fileno() < 0:
                    return
                continue
            with self.lock:
                self.counters.received += 1
            try:
                self._datagram(data, peer)
            except Exception:  # noqa: BLE001 - a datagram must never kill the receive thread
                with self.lock:
                    self.counters.garbage += 1

    def _send_to(self, datagram: bytes, addr: tuple[str, int]) -> bool:
        """Send one datagram (:func:`send_past_refusals`), noting who has gone; False if ``addr`` itself has."""
        gone = send_past_refusals(self.sock, datagram, addr)
        if gone:
            self._clients_gone(gone)
        return addr not in gone

    def _clients_gone(self, gone: set[tuple[str, int]]) -> None:
        """The kernel reported these ports unreachable: if our client's is among them, it has gone."""
        with self.changed:
            if self.peer is not None and tuple(self.peer) in gone:
                self.link_lost = True
                self._release_link("client vanished")
                self._serve_waiting()
                self.changed.notify_all()

    def _release_link(self, why: str) -> None:
        self.peer = None
        self.blocks.clear()
        self._drop_queued()
        if self.on_event:
            self.on_event(f"LINK: released ({why})")

    def _drop_queued(self) -> None:
        """Forget the replies waiting to go out: they are a departed client's. Left queued, they would hold
        the next client's replies back, or crowd them out of a full queue, and cflib waits forever for a lost one."""
        while True:
            try:
                self._tx.get_nowait()
            except queue.Empty:
                return

    def _datagram(self, data: bytes, peer: tuple[str, int]) -> None:
        if self._fault(self.faults.silent_after_s):
            return
        if self.faults.drop_prob and self._rng.random() < self.faults.drop_prob:
            return
        pk = crtp.parse(data)
        with self.changed:
            if pk is None:
                self.counters.garbage += 1
                return
            if self.peer != peer and _is_power_command(pk) and self.peer is not None:
                # the nRF answers a power command from whoever sends it, beside a held link: over the radio any
                # Crazyradio reaches it, and cflib's PowerSwitch opens a link of its own next to a program's
                self.counters.packets += 1
                self._power(pk.data[1], pk.data[2:], reply_to=peer)
                return
            if self.peer != peer and not self._claim(peer):
                self._wait_for_link(pk, peer)
                return
            self._accept(pk)

    def _accept(self, pk: crtp.Packet) -> None:
        """Handle one packet of the active client."""
        self.counters.packets += 1
        self.last_rx_s = self.now()
        try:
            self._handle(pk)
        except (struct.error, IndexError, ValueError, KeyError, OverflowError) as exc:
            if isinstance(exc, fc.NonFinite):
                self.counters.rejected += 1
            else:
                self.counters.garbage += 1
        self.changed.notify_all()

    def _wait_for_link(self, pk: crtp.Packet, peer: tuple[str, int]) -> None:
        """A newcomer's packet waits while the link is held, and the holder is asked whether it is still there.

        A client that has just closed its port is found out by the probe (the kernel answers it
        with port-unreachable), so a program that reconnects at once loses nothing; a live holder
        keeps the link and the newcomer's datagrams count as ``foreign`` after ``NEWCOMER_WAIT_S``.
        """
        if len(self._waiting) >= NEWCOMER_QUEUE:
            self.counters.foreign += 1
            return
        self._waiting.append((self.now(), pk, peer))
        if self.peer is not None and self.now() - self._probed_s > PING_PERIOD_S / 10:
            self._probed_s = self.now()
            self._send_to(bytes([crtp.NULL_HEADER]), self.peer)

    def _serve_waiting(self) -> None:
        """Give the link to the first waiting newcomer once it is free, and replay its packets in order."""
        now = self.now()
        while self._waiting and now - self._waiting[0][0] > NEWCOMER_WAIT_S:
            self._waiting.popleft()
            self.counters.foreign += 1
        if not self._waiting:
            return
        newcomer = self._waiting[0][2]
        if not self._claim(newcomer):
            return
        mine = [pk for _, pk, p in self._waiting if p == newcomer]
        self._waiting = deque(w for w in self._waiting if w[2] != newcomer)
        for pk in mine:
            self._accept(pk)

    def _claim(self, peer: tuple[str, int]) -> bool:
        """``peer`` becomes the active client if the link is free (or silent with the motors off)."""
        if self.peer is not None:
            silent = self.now() - self.last_rx_s
            logging = any(b.period_s is not None for b in self.blocks.values())
            if self.motors or logging or silent < LINK_FREE_AFTER_S:
                return False
        self._drop_queued()
        self.peer = peer
        self.link_lost = self._vanished_noted = False
        # cflib's close_link ends every session with a zero rpyt setpoint, a low-level one; a new session
        # starts with the priority relaxed so that its high-level commands are obeyed (our choice: the
        # firmware keeps the priority until a notify-setpoint-stop or a reboot)
        self._relax_priority()
        self.blocks.clear()
        self.counters.links += 1
        self.last_rx_s = self.now()
        self._print("SYS: Crazyflie emulated by TornadoDrone (CRTP over UDP)")
        self._print(f"SYS: controller {self.controller}, protocol version {crtp.PROTOCOL_VERSION}")
        return True

    def _handle(self, pk: crtp.Packet) -> None:  # noqa: C901 - one branch per CRTP port
        port, ch, data = pk.port, pk.channel, pk.data
        if pk.null:
            return
        if _is_power_command(pk):
            self._power(data[1], data[2:])  # the nRF's, answered with the STM powered down too
            return
        if not self.powered:
            return
        if port == crtp.LINKCTRL:
            if ch == crtp.LINK_ECHO:
                self._send(crtp.LINKCTRL, ch, data)
            elif ch == crtp.LINK_SOURCE:
                self._send(crtp.LINKCTRL, ch, b"Bitcraze Crazyflie")
        elif port == crtp.PLATFORM:
            self._handle_platform(ch, data)
        elif port == crtp.LOGGING:
            self._handle_log(ch, data)
        elif port == crtp.PARAM:
            self._handle_param(ch, data)
        elif port == crtp.MEM:
            self._handle_mem(ch, data)
        elif port == crtp.COMMANDER_GENERIC:
            if ch == 0:
                self._apply(fc.decode_generic(data, self._param("posCtlPid", "thrustBase")))
            elif ch == 1 and data[0] == crtp.META_NOTIFY_SETPOINT_STOP:
                self._relax_priority()
                self._hold_here("hl")  # the high-level commander takes over where the drone is
        elif port == crtp.COMMANDER and ch == 0:
            self._apply(fc.decode_rpyt(data, self._param("posCtlPid", "thrustBase")))
        elif port == crtp.SETPOINT_HL:
            self._handle_hl(data)
        elif port == crtp.LOCALIZATION:
            self._handle_localization(ch, data)
        elif port == crtp.SUPERVISOR:
            self._handle_supervisor(ch, data)

    # ------------------------------------------------------------------ services
    def _handle_platform(self, ch: int, data: bytes) -> None:
        if ch == crtp.PLATFORM_VERSION and data[0] == crtp.VERSION_GET_PROTOCOL:
            self._send(crtp.PLATFORM, ch, bytes([crtp.VERSION_GET_PROTOCOL, crtp.PROTOCOL_VERSION]))
        elif ch == crtp.PLATFORM_VERSION and data[0] == crtp.VERSION_GET_FIRMWARE:
            self._send(crtp.PLATFORM, ch, bytes([crtp.VERSION_GET_FIRMWARE]) + b"tornadodrone-emulator")
        elif ch == crtp.PLATFORM_COMMAND and data[0] == crtp.PLATFORM_REQUEST_ARMING:
            self._arm(bool(data[1]))

    def _toc_reply(self, cmd: int, entries: list[tuple[int, str, str]], data: bytes) -> bytes | None:
        if cmd == crtp.TOC_INFO_V2:
            return struct.pack("<BHIBB", cmd, len(entries), _toc_crc(entries), crtp.LOG_MAX_BLOCKS, 128)
        if cmd == crtp.TOC_ITEM_V2:
            idx = struct.unpack("<H", data[1:3])[0]
            if idx < len(entries):
                t, g, n = entries[idx]
                return bytes([cmd, data[1], data[2], t]) + f"{g}\0{n}\0".encode()
        return None

    def _update_battery(self, now: float) -> None:
        """The battery voltage now: its sag under the rotors' present load and what the flight has drawn."""
        w, real = self.world, self.world.cfg.realism
        load = float(w.kf[0] * (w.rpm[0] ** 2).sum() / (w.mass[0] * cf.GRAVITY_MPS2)) if self.motors else 0.0
        if self._battery_t is not None:
            self._battery_used_s += load * max(0.0, now - self._battery_t)
        self._battery_t = now
        self.battery_v = (self.battery_start_v - real.battery_sag_v * load
                          - real.battery_discharge_vps * self._battery_used_s)  # fmt: skip

    def _log_values(self) -> list[float]:
        """Every log TOC variable's current value, in TOC order, in the firmware's units."""
        w, now = self.world, self.now()
        self._update_battery(now)
        pos, vel = w.pos[0], w.vel[0]
        if w.cfg.realism.onboard_estimator:  # what the firmware would log: its estimate
            pos, vel = w.onboard.est[0, :3], w.onboard.est[0, 3:]
        flying = bool(self.motors)
        noise = self._telemetry_rng.standard_normal(9)
        rpy = np.degrees(quat_to_rpy(w.quat)[0]) + ATTITUDE_NOISE_DEG * noise[:3] * [1, 1, 0]
        qx, qy, qz, qw = w.quat[0]
        gyro = np.degrees(w.omega[0] + GYRO_NOISE_RAD_S[flying] * noise[3:6])
        # specific force in the body frame [g]: what the accelerometer reads
        body = Rotation.from_quat(w.quat[0]).inv().apply(self._acc_world + [0.0, 0.0, cf.GRAVITY_MPS2])
        acc_g = body / cf.GRAVITY_MPS2 + ACC_NOISE_G[flying] * noise[6:9]
        vbat = self.battery_v + VBAT_NOISE_V * self._telemetry_rng.standard_normal()
        acc_est_g = self._acc_world / cf.GRAVITY_MPS2  # the estimator's world acceleration, gravity removed [g]
        tgt = self.target
        pwm = np.clip(w.rpm[0] / cf.MAX_RPM, 0, 1) * 65535 if self.motors else np.zeros(4)
        if self.motors and self._resting_on_floor():  # an attitude thrust that cannot lift: the motors get it
            base = self._param("posCtlPid", "thrustBase")
            pwm = np.full(4, float(np.clip(base * (1.0 + self.command_acc[2] / fc.GRAVITY_MPS2), 0.0, 65535.0)))
        thrust = float(pwm.mean()) if self.motors else 0.0
        var = 1e-4 + 1e-6 * math.sin(now)  # converged kalman position variance [m^2]
        sup = self._supervisor_bits()
        values = {
            # the firmware logs pitch with the legacy inverted sign
            "stateEstimate": [*pos, *vel, *acc_est_g, rpy[0], -rpy[1], rpy[2], qx, qy, qz, qw],
            "stateEstimateZ": [*(pos * 1000), *(vel * 1000)],
            "stabilizer": [rpy[0], -rpy[1], rpy[2], thrust],
            "ctrltarget": [*tgt, *self.command_vel, 0.0, 0.0, 0.0, 0.0, 0.0, math.degrees(self.target_yaw_rad)],
            "gyro": list(gyro),
            "acc": list(acc_g),
            "pm": [vbat, 0.0, vbat * 1000, 0, int(100 * (vbat - 3.0) / 1.2)],
            "kalman": [int(flying), *pos, *vel, 0.0, 0.0, 0.0, var, var, var, var, var, var, 1e-4, 1e-4, 1e-4,
                       qw, qx, qy, qz],  # fmt: skip
            "motor": [*pwm, *pwm],
            "pwm": list(pwm),
            "supervisor": [sup],
            "sys": [int(self.armed), int(self.is_flying()), 0],
            "locSrv": list(self.extpose) if self.extpose else [0.0] * 7,
            "range": [max(0.0, pos[2]) * 1000, *room_ranges_mm(w.pos[0], w.quat[0], self.room_m)],
            "controller": [thrust, rpy[0], -rpy[1], rpy[2], rpy[0], -rpy[1], rpy[2], *gyro],
            "activeMarker": [0, int("bcActiveMarker" in self.decks)],
            # no base station in sight: nothing received, so nothing to the estimator
            "lighthouse": [0, (1 << fm.LH_BASE_STATIONS) - 1 if "bcLighthouse4" in self.decks else 0, 0, 0, 0, 0],
            # a colour LED deck at room temperature, never throttled; its LED currents are not modelled
            **{f"colorLed{d[-3:]}": [COLOR_LED_DECK_TEMP_C * (d in self.decks), 0, 0, 0, 0, 0]
               for d in toc.COLOR_LED_DECKS},
        }
        return [v for group in values.values() for v in group]

    def _handle_log(self, ch: int, data: bytes) -> None:
        if ch == crtp.LOG_CH_TOC:
            reply = self._toc_reply(data[0], [(v.type_id, v.group, v.name) for v in toc.LOG_TOC], data)
            if reply:
                self._send(crtp.LOGGING, crtp.LOG_CH_TOC, reply)
            return
        if ch != crtp.LOG_CH_SETTINGS:
            return
        cmd = data[0]
        if cmd == crtp.LOG_RESET:
            self.blocks.clear()
            self._send(crtp.LOGGING, ch, bytes([cmd, 0, 0]))
            return
        block = data[1]
        self._send(crtp.LOGGING, ch, bytes([cmd, block, self._log_command(cmd, block, data[2:])]))

    def _log_command(self, cmd: int, block: int, body: bytes) -> int:
        """Carry out one log settings command; the firmware's errno (0: ok)."""
        if cmd in (crtp.LOG_CREATE_BLOCK_V2, crtp.LOG_APPEND_BLOCK_V2):
            if cmd == crtp.LOG_CREATE_BLOCK_V2:
                if block in self.blocks:
                    return EEXIST
                if len(self.blocks) >= crtp.LOG_MAX_BLOCKS:
                    return ENOMEM
                self.blocks[block] = _LogBlock()
            elif block not in self.blocks:
                return ENOENT
            new = []
            for k in range(0, len(body) - 2, 3):
                type_byte, idx = body[k], body[k + 1] | body[k + 2] << 8
                fetch = type_byte & 0x0F
                if idx >= len(toc.LOG_TOC) or fetch not in toc.LOG_FORMATS:
                    return ENOENT  # memory variables (id 0xFFFF) are not emulated
                new.append((idx, fetch))
            trial = _LogBlock(self.blocks[block].vars + new)
            if trial.size() > crtp.LOG_MAX_LEN:
                return E2BIG
            self.blocks[block].vars = trial.vars
            return 0
        if cmd in (crtp.LOG_START, crtp.LOG_STOP, crtp.LOG_DELETE_BLOCK):
            if block not in self.blocks:
                return ENOENT
            if cmd == crtp.LOG_START:
                self.blocks[block].period_s = max(body[0], 1) * 0.01
                self.blocks[block].next_s = self.now()
            elif cmd == crtp.LOG_STOP:
                self.blocks[block].period_s = None
            else:
                del self.blocks[block]
            return 0
        return ENOEXEC

    def _param(self, group: str, name: str) -> float:
        return self.params[toc.param_index(group, name)]

    def _param_entries(self) -> list[tuple[int, str, str]]:
        out = []
        for p in toc.PARAM_TOC:
            meta = p.type_id | (toc.PARAM_RONLY if p.readonly else 0) | (toc.PARAM_EXTENDED if p.persistent else 0)
            out.append((meta, p.group, p.name))
        return out

    def _pack_param(self, idx: int, value: float) -> bytes:
        return _pack_value(toc.PARAM_TOC[idx].type_id, value, toc.PARAM_FORMATS)

    def _handle_param(self, ch: int, data: bytes) -> None:
        """Param TOC, read, write and misc commands, with the replies of the firmware's param_logic.c.

        An unknown index gets ``[id, ENOENT]``; a write to a read-only param gets no reply (cflib
        refuses those itself, so only a raw client sees it).
        """
        if ch == crtp.PARAM_CH_TOC:
            reply = self._toc_reply(data[0], self._param_entries(), data)
            if reply:
                self._send(crtp.PARAM, ch, reply)
            return
        if ch == crtp.PARAM_CH_MISC:
            self._handle_param_misc(data)
            return
        idx = struct.unpack("<H", data[:2])[0]
        if idx not in self.params:
            self._send(crtp.PARAM, ch, data[:2] + bytes([ENOENT]))
            return
        if ch == crtp.PARAM_CH_READ:
            self._send(crtp.PARAM, ch, data[:2] + b"\0" + self._pack_param(idx, self.params[idx]))
        elif ch == crtp.PARAM_CH_WRITE and not toc.PARAM_TOC[idx].readonly:
            fmt = toc.PARAM_FORMATS[toc.PARAM_TOC[idx].type_id]
            (value,) = struct.unpack(fmt, data[2 : 2 + struct.calcsize(fmt)])
            self._set_param(idx, value)
            self._send(crtp.PARAM, ch, data[:2] + self._pack_param(idx, self.params[idx]))

    def _set_param(self, idx: int, value: float) -> None:
        if not math.isfinite(value):
            raise fc.NonFinite("non-finite param value")
        self.params[idx] = value
        p = toc.PARAM_TOC[idx]
        if (p.group, p.name) == ("stabilizer", "stop") and value:
            self._lock("stabilizer.stop")  # the supervisor counts it as an emergency stop
        elif (p.group, p.name) == ("kalman", "resetEstimation") and value:
            self.params[idx] = 0  # the estimator resets at once, as the firmware clears the flag
        elif (p.group, p.name) == ("system", "arm"):
            self._arm(bool(value))
        elif (p.group, p.name) in toc.GAIN_FIELDS:
            self._set_gain(toc.GAIN_FIELDS[p.group, p.name], float(value))

    def _set_gain(self, field: str, value: float) -> None:
        """A controller gain param feeds the onboard ``crazyflie-pid`` cascade the world flies, from the next tick."""
        w = self.world
        ctrl = w.params.ctrl
        w.params = w.params._replace(ctrl=ctrl._replace(cf=ctrl.cf._replace(**{field: value})))

    def _set_by_name(self, data: bytes) -> None:
        """``[cmd, group\\0, name\\0, type, value]``; the reply ends after the names with an errno (param_logic.c)."""
        group, name, rest = data[1:].split(b"\0", 2)
        head = data[: 1 + len(group) + 1 + len(name) + 1]
        try:
            idx = toc.param_index(group.decode(), name.decode())
        except (KeyError, UnicodeDecodeError):
            self._send(crtp.PARAM, crtp.PARAM_CH_MISC, head + bytes([ENOENT]))
            return
        p = toc.PARAM_TOC[idx]
        if not rest or rest[0] != p.type_id:
            error = EINVAL
        elif p.readonly:
            error = EACCES
        else:
            fmt = toc.PARAM_FORMATS[p.type_id]
            self._set_param(idx, struct.unpack(fmt, rest[1 : 1 + struct.calcsize(fmt)])[0])
            error = 0
        self._send(crtp.PARAM, crtp.PARAM_CH_MISC, head + bytes([error]))

    def _handle_param_misc(self, data: bytes) -> None:
        cmd = data[0]
        if cmd == crtp.MISC_SETBYNAME:
            self._set_by_name(data)
            return
        idx = struct.unpack("<H", data[1:3])[0]
        head = data[:3]
        if idx >= len(toc.PARAM_TOC):
            self._send(crtp.PARAM, crtp.PARAM_CH_MISC, head + bytes([ENOENT]))
            return
        p = toc.PARAM_TOC[idx]
        if cmd in (crtp.MISC_GET_EXTENDED_TYPE, crtp.MISC_GET_EXTENDED_TYPE_V2):
            ext = bytes([1 if p.persistent else 0])
            self._send(crtp.PARAM, crtp.PARAM_CH_MISC, head + (b"\0" + ext if cmd == crtp.MISC_GET_EXTENDED_TYPE_V2
                                                               else ext))  # fmt: skip
        elif cmd in (crtp.MISC_GET_DEFAULT_VALUE, crtp.MISC_GET_DEFAULT_VALUE_V2):
            status = b"\0" if cmd == crtp.MISC_GET_DEFAULT_VALUE_V2 else b""
            self._send(crtp.PARAM, crtp.PARAM_CH_MISC, head + status + self._pack_param(idx, p.default))
        elif not p.persistent:
            self._send(crtp.PARAM, crtp.PARAM_CH_MISC, head + bytes([ENOENT]))  # not persistent
        elif cmd == crtp.MISC_PERSISTENT_STORE:
            self.stored[idx] = self.params[idx]
            self._save_state()
            self._send(crtp.PARAM, crtp.PARAM_CH_MISC, head + b"\0")
        elif cmd == crtp.MISC_PERSISTENT_CLEAR:
            self.stored.pop(idx, None)
            self._save_state()
            self._send(crtp.PARAM, crtp.PARAM_CH_MISC, head + b"\0")
        elif cmd == crtp.MISC_PERSISTENT_GET_STATE:
            body = self._pack_param(idx, p.default)
            if idx in self.stored:
                body += self._pack_param(idx, self.stored[idx])
            self._send(crtp.PARAM, crtp.PARAM_CH_MISC, head + bytes([int(idx in self.stored)]) + body)

    def _handle_mem(self, ch: int, data: bytes) -> None:
        """Memory info, read and write (:mod:`~tornadodrone.link.firmware_mem`); a bad id or range gets EIO."""
        if ch == crtp.MEM_CH_INFO:
            if data[0] == crtp.MEM_INFO_NBR:
                self._send(crtp.MEM, ch, bytes([crtp.MEM_INFO_NBR, len(self.memories)]))
            elif data[0] == crtp.MEM_INFO_DETAILS and data[1] < len(self.memories):
                m = self.memories[data[1]]
                body = struct.pack("<BBBI", crtp.MEM_INFO_DETAILS, data[1], m.type_id, m.reported_size)
                self._send(crtp.MEM, ch, body + m.serial)
            return
        mem_id, addr = struct.unpack("<BI", data[:5])
        mem = self.memories[mem_id] if mem_id < len(self.memories) else None
        if ch == crtp.MEM_CH_READ:
            n = data[5]
            chunk = mem.read(addr, n) if mem is not None and n <= 24 else None
            status = 0 if chunk is not None else EIO
            self._send(crtp.MEM, ch, struct.pack("<BIB", mem_id, addr, status) + (chunk or b""))
        elif ch == crtp.MEM_CH_WRITE:
            ok = mem is not None and mem.write(addr, data[5:])
            if ok and mem.type_id == fm.MEM_TYPE_EEPROM:
                self._save_state()
            self._send(crtp.MEM, ch, struct.pack("<BIB", mem_id, addr, 0 if ok else EIO))  # EIO: cflib's write fails

    def _handle_localization(self, ch: int, data: bytes) -> None:
        if ch == crtp.LOC_CH_POSITION:
            x, y, z = struct.unpack("<3f", data[:12])
            fc._finite(x, y, z)
            self.extpose, self.last_extpose_s = (x, y, z, 0.0, 0.0, 0.0, 1.0), self.now()
        elif ch == crtp.LOC_CH_GENERIC and data[0] == crtp.LOC_EXT_POSE:
            pose = struct.unpack("<7f", data[1:29])
            fc._finite(*pose)
            self.extpose, self.last_extpose_s = pose, self.now()
        elif ch == crtp.LOC_CH_GENERIC and data[0] == crtp.LOC_LH_PERSIST_DATA and len(data) >= 5:
            self._persist_lighthouse(*struct.unpack("<HH", data[1:5]))
        elif ch == crtp.LOC_CH_GENERIC and data[0] == crtp.LOC_EMERGENCY_STOP:
            self._lock("emergency stop")
        elif ch == crtp.LOC_CH_GENERIC and data[0] == crtp.LOC_EMERGENCY_STOP_WATCHDOG:
            self.estop_watchdog_s = self.now()

    def _persist_lighthouse(self, geo_mask: int, calib_mask: int) -> None:
        """Store the base stations the masks name (bit i: base station i), then answer as the firmware does.

        crtp_localization_service.c answers ``(LH_PERSIST_DATA, ok)``; base stations beyond the
        firmware's count are skipped, not failed.
        """
        if self.lighthouse_mem is not None:
            for bs in range(fm.LH_BASE_STATIONS):
                for kind, mask in (("geo", geo_mask), ("calib", calib_mask)):
                    if mask >> bs & 1:
                        self.lighthouse_stored[kind][bs] = self.lighthouse_mem.struct_bytes(bs, kind == "calib")
            self._save_state()
        self._send(crtp.LOCALIZATION, crtp.LOC_CH_GENERIC, bytes([crtp.LOC_LH_PERSIST_DATA, 1]))

    def is_flying(self) -> bool:
        """The supervisor's "is flying": the motors run, or ran within the last 2 s (a locked drone is not)."""
        return not self.locked and (self.motors or self.now() - self.last_thrust_s < IS_FLYING_HYSTERESIS_S)

    def _supervisor_bits(self) -> int:
        # firmware supervisor.c: bit 0 can be armed (pre-flight checks passed, not yet armed), 1 armed, 2 auto
        # arm, 3 can fly (motors allowed), 4 flying (2 s of hysteresis), 6 locked; 8 the high-level planner
        # flying or landing, 9 its last plan's time is up (planner.c plan_is_finished: true before any plan,
        # and whatever stopped it). Not modelled: 5 tumbled, 7 crashed, and 10 disabled, which the firmware's
        # CRTP paths never set (a low-level setpoint stops the planner: commander.c)
        can_arm = not self.armed and not self.locked  # can fly: armed (a locked drone is never armed)
        hl_active = self.mode == "hl" and self.motors
        hl_finished = self.now() >= self.hl_ends_s
        return (int(can_arm) | (int(self.armed) << 1) | (int(self.auto_arm) << 2) | (int(self.armed) << 3)
                | (int(self.is_flying()) << 4) | (int(self.locked) << 6) | (int(hl_active) << 8)
                | (int(hl_finished) << 9))  # fmt: skip

    def _handle_supervisor(self, ch: int, data: bytes) -> None:
        cmd = data[0]
        if ch == crtp.SUP_CH_COMMAND and cmd == crtp.SUP_ARM:
            ok = self._arm(bool(data[1]))
            self._send(crtp.SUPERVISOR, ch, bytes([cmd | 0x80, int(ok), int(self.armed)]))
        elif ch == crtp.SUP_CH_COMMAND and cmd == crtp.SUP_RECOVER:
            recovered = not self.motors
            if recovered:  # as a person would: set the drone upright on the floor where it lies
                self.drone_start_m = (float(self.world.pos[0, 0]), float(self.world.pos[0, 1]))
                self._place_on_floor()
            self._send(crtp.SUPERVISOR, ch, bytes([cmd | 0x80, 1, int(recovered)]))
        elif ch == crtp.SUP_CH_COMMAND and cmd == crtp.SUP_EMERGENCY_STOP:
            self._lock("emergency stop")
        elif ch == crtp.SUP_CH_COMMAND and cmd == crtp.SUP_EMERGENCY_STOP_WATCHDOG:
            self.estop_watchdog_s = self.now()
        elif ch == crtp.SUP_CH_INFO and cmd == crtp.SUP_GET_STATE:
            self._send(crtp.SUPERVISOR, ch, bytes([cmd | 0x80]) + struct.pack("<H", self._supervisor_bits()))

    def _arm(self, arm: bool) -> bool:
        """An arming request; False where the supervisor refuses it (a locked drone cannot be armed)."""
        if arm:
            if not self.locked:
                self.armed = True
            return not self.locked
        if self.motors:  # supervisor_state_machine.c: disarmed while flying is a free fall, then locked
            self._lock("disarmed in flight")
            return True
        self._cut("disarmed")
        # with auto-arm the supervisor's next pass finds the pre-flight checks passed and arms again
        self.armed = self.auto_arm and not self.locked
        return True

    def _relax_priority(self) -> None:
        """The high-level commander may fly again (commander.c ``commanderRelaxPriority``)."""
        self.low_level_priority, self._hl_ignored_said = False, False

    def _lock(self, why: str) -> None:
        """Motors off and the drone locked until a reboot, as the firmware's supervisor leaves it. A locked
        drone is disarmed and :meth:`_arm` refuses to arm it, so ``armed`` alone says whether motors may run."""
        self._cut(why)
        self.armed = False
        if not self.locked:
            self.locked = True
            self._print(f"SUP: locked ({why}), reboot required")

    # ------------------------------------------------------------------ commander
    def _clip_target(self, pos: np.ndarray) -> np.ndarray:
        """``pos`` inside the arena; a target clipped at a wall or the ceiling is said on the console (at most
        once a second). One below the floor is not: landing programs command that, and a drone just sits there."""
        lim = self.arena_m
        clipped = np.clip(pos, [-lim[0], -lim[1], 0.0], lim)
        at_wall = not np.array_equal(clipped[:2], pos[:2]) or pos[2] > lim[2]
        if at_wall and self.now() - self._clip_said_s > 1.0 and np.isfinite(pos).all():
            self._clip_said_s = self.now()
            self._print(f"CMDR: target ({pos[0]:.2f}, {pos[1]:.2f}, {pos[2]:.2f}) m clipped to the arena "
                        f"(+-{lim[0]:g}, +-{lim[1]:g}, 0..{lim[2]:g} m)")  # fmt: skip
        return clipped

    def _start_motors(self) -> bool:
        if not self.armed or self._param("stabilizer", "stop"):
            return False
        if not self.motors:
            self.target = self.world.pos[0].copy()
            self.target_yaw_rad = float(self.world.rpy[0, 2])
        self.motors = True
        return True

    def _apply(self, sp: fc.Setpoint) -> None:
        """A low-level setpoint: it takes over from the high-level commander and feeds the watchdog."""
        self.low_level_priority = True
        if sp.kind == "stop":
            self._cut("stop setpoint" if self.motors else "")
            return
        self.setpoints_received += 1
        self.last_setpoint_s = self.now()
        self.hl_plan, self.hl_traj = None, None
        if not self._start_motors():
            return
        if sp.kind == "position":
            self.mode = "low"
            self.target = self._clip_target(np.array(sp.pos_m))
            self.target_yaw_rad = sp.yaw_rad
            self.command_vel[:] = 0.0
            return
        self.mode = sp.kind  # velocity | attitude
        yaw = float(self.world.rpy[0, 2])
        rot = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
        if sp.kind == "velocity":
            v = np.array(sp.vel_mps)
            self.command_vel = rot @ v if sp.body_frame else v
            self.command_acc[:] = 0.0
        else:
            self.command_acc = rot @ np.array(sp.acc_mps2)
        self.command_z = sp.z_m
        self.command_yawrate = sp.yawrate_rad_s or 0.0

    def _level_out(self) -> None:
        """The supervisor's WarningLevelOut (supervisor.c ``supervisorOverrideSetpoint``): x and y uncontrolled
        with roll and pitch level and no yaw rate, so the drone coasts on at its speed; z as the last setpoint
        set it (a height held, a vertical speed kept, or a thrust)."""
        if self.mode == "low":  # a position setpoint: its height stays the target
            self.command_z, self.command_vel[2], self.command_acc[2] = float(self.target[2]), 0.0, 0.0
        self.z_from_thrust = self.mode == "attitude"
        self.mode = "level"
        self.command_vel[:2] = self.world.vel[0, :2]
        self.command_acc[:2] = 0.0
        self.command_yawrate = 0.0

    def _hold_here(self, mode: str) -> None:
        self.mode = mode
        self.target = self.world.pos[0].copy()
        self.command_vel[:] = 0.0
        self.last_setpoint_s = self.now()

    def _cut(self, why: str = "") -> None:
        if self.motors and why:
            self._print(f"CMDR: motors off ({why})")
        self.motors = False
        self.mode, self.hl_plan, self.hl_traj = "idle", None, None
        self.command_vel[:] = 0.0
        self.command_acc[:] = 0.0

    def _handle_hl(self, data: bytes) -> None:  # noqa: C901 - one branch per high-level command
        cmd = data[0]
        if self.low_level_priority and cmd not in (crtp.HL_DEFINE_TRAJECTORY, crtp.HL_SET_GROUP_MASK):
            if not self._hl_ignored_said:  # ours, not the firmware's: it says nothing
                self._print("HL: ignored, low-level setpoints have priority until commander.send_notify_setpoint_stop")
                self._hl_ignored_said = True
            return
        if cmd == crtp.HL_STOP:
            self._cut("high-level stop")
        elif cmd in (crtp.HL_TAKEOFF_2, crtp.HL_LAND_2, crtp.HL_TAKEOFF, crtp.HL_LAND):
            if cmd in (crtp.HL_TAKEOFF_2, crtp.HL_LAND_2):
                _, _, height, yaw, use_current, duration = struct.unpack("<BBff?f", data[:15])
            else:
                (_, _, height, duration), yaw, use_current = struct.unpack("<BBff", data[:10]), 0.0, True
            fc._finite(height, yaw, duration)
            land = cmd in (crtp.HL_LAND_2, crtp.HL_LAND)
            if not land and not self._start_motors():
                return
            if land and not self.motors:
                return
            start = self._hl_start_point()
            end = self._clip_target(np.array([start[0], start[1], height]))
            yaw_end = self.target_yaw_rad if use_current else yaw
            self._plan(start, end, yaw_end, duration, land)
        elif cmd in (crtp.HL_GO_TO, crtp.HL_GO_TO_2):
            if cmd == crtp.HL_GO_TO_2:
                _, _, relative, linear, x, y, z, yaw, duration = struct.unpack("<BBBBfffff", data[:24])
            else:
                (_, _, relative, x, y, z, yaw, duration), linear = struct.unpack("<BBBfffff", data[:23]), 0
            fc._finite(x, y, z, yaw, duration)
            if not self.motors:
                return  # the firmware's go_to needs a flying drone (take off first)
            start = self._hl_start_point()
            end = start + np.array([x, y, z]) if relative else np.array([x, y, z])
            yaw_end = self.target_yaw_rad + yaw if relative else yaw
            self._plan(start, self._clip_target(end), yaw_end, duration, False, bool(linear))
        elif cmd == crtp.HL_DEFINE_TRAJECTORY:
            _, traj_id, location, kind, offset, n_pieces = struct.unpack("<BBBBIB", data[:10])
            if location != crtp.TRAJ_LOCATION_MEM or traj_id >= MAX_TRAJECTORIES or kind not in (
                crtp.TRAJ_TYPE_POLY4D, crtp.TRAJ_TYPE_POLY4D_COMPRESSED
            ):
                self.counters.rejected += 1
                self._print(f"HL: trajectory {traj_id} refused (location {location}, type {kind})")
                return
            parse = fc.parse_poly4d if kind == crtp.TRAJ_TYPE_POLY4D else fc.parse_compressed
            self.trajectories[traj_id] = parse(bytes(self.traj_memory), offset, n_pieces)
        elif cmd in (crtp.HL_START_TRAJECTORY, crtp.HL_START_TRAJECTORY_2):
            self._start_trajectory(cmd, data)
        elif cmd == crtp.HL_SPIRAL:
            _, _, sideways, clockwise, angle, r0, rf, ascent, duration = struct.unpack("<BBBBfffff", data[:24])
            fc._finite(angle, r0, rf, ascent, duration)
            if not self.motors or duration <= 0:
                self.counters.rejected += 1
                self._print("HL: spiral not started (not flying, or a duration that is not positive)")
                return
            traj = fc.spiral_trajectory(self._hl_start_point(), self.target_yaw_rad, bool(sideways), bool(clockwise),
                                        angle, r0, rf, ascent, duration)  # fmt: skip
            self._fly_trajectory(traj, 1.0, np.zeros(3), 0.0, False)

    def _start_trajectory(self, cmd: int, data: bytes) -> None:
        if cmd == crtp.HL_START_TRAJECTORY_2:
            _, _, relative, relative_yaw, reverse, traj_id, time_scale = struct.unpack("<BBBBBBf", data[:10])
        else:
            _, _, relative, reverse, traj_id, time_scale = struct.unpack("<BBBBBf", data[:9])
            relative_yaw = 0
        fc._finite(time_scale)
        traj = self.trajectories.get(traj_id)
        if isinstance(traj, fc.CompressedTrajectory) and (time_scale != 1 or reverse):
            traj = None  # the firmware refuses these (crtp_commander_high_level.c: ENOEXEC)
        if traj is None or time_scale <= 0 or not self.motors:
            self.counters.rejected += 1
            self._print(f"HL: trajectory {traj_id} not started (undefined, bad time scale or not flying)")
            return
        total = float(traj.durations_s.sum())
        first, yaw0, _ = fc.trajectory_point(traj, total if reverse else 0.0)
        origin = self._hl_start_point() - first if relative else np.zeros(3)
        yaw_offset = self.target_yaw_rad - yaw0 if relative_yaw else 0.0
        self._fly_trajectory(traj, time_scale, origin, yaw_offset, bool(reverse))

    def _fly_trajectory(self, traj: fc.Trajectory | fc.CompressedTrajectory, time_scale: float, origin: np.ndarray,
                        yaw_offset: float, reverse: bool) -> None:  # fmt: skip
        """Fly ``traj`` from now, shifted by ``origin`` [m] and ``yaw_offset`` [rad] (a trajectory or a spiral)."""
        self.hl_plan = None
        self.hl_traj = (traj, self.now(), time_scale, origin, yaw_offset, reverse)
        self.hl_ends_s = self.now() + float(traj.durations_s.sum()) * time_scale
        self.mode = "hl"
        self.last_setpoint_s = self.now()

    def _hl_start_point(self) -> np.ndarray:
        """Where a new high-level segment starts: the current target while flying, else the drone."""
        return self.target.copy() if self.motors else self.world.pos[0].copy()

    def _plan(self, start: np.ndarray, end: np.ndarray, yaw_end: float, duration_s: float, land: bool,
              linear: bool = False) -> None:  # fmt: skip
        self.hl_traj = None
        self.hl_plan = fc.Plan(start, end, self.target_yaw_rad, yaw_end, self.now(), max(duration_s, 0.05), land,
                               linear)  # fmt: skip
        self.hl_ends_s = self.hl_plan.t0_s + self.hl_plan.duration_s
        self.mode = "hl"
        self.last_setpoint_s = self.now()

    # ------------------------------------------------------------------ simulation
    def _sim_loop(self) -> None:
        """Tick at ``EMULATOR_HZ`` on the wall clock: late ticks are caught up back to back.

        Behind by more than ``MAX_CATCH_UP_S`` (a stalled machine), the world skips ahead rather
        than racing, and the console says how far it fell behind (``counters.late_s``).
        """
        dt = 1.0 / EMULATOR_HZ
        next_t = time.monotonic()
        while not self._stop.is_set():
            with self.changed:
                try:
                    self._tick(dt)
                except Exception:  # noqa: BLE001 - whatever a client sent, the drone must keep its clock
                    self.counters.resets += 1
                    self._cut("internal error, state reset")
                    self._place_on_floor()
                self.changed.notify_all()
            next_t += dt
            late = time.monotonic() - next_t
            if late > MAX_CATCH_UP_S:
                with self.lock:
                    self.counters.late_s += late
                    self._print(f"SYS: {late * 1000:.0f} ms behind real time, the world skipped ahead "
                                f"(a busy machine)")  # fmt: skip
                next_t = time.monotonic()
            elif late < 0:
                time.sleep(-late)

    def _tick(self, dt: float) -> None:
        self.ticks += 1
        self._serve_waiting()
        self._firmware_tick(dt)
        self.target_yaw_rad = math.remainder(self.target_yaw_rad, 2 * math.pi) if math.isfinite(
            self.target_yaw_rad) else float(self.world.rpy[0, 2])  # fmt: skip
        self._step_world()
        self._stream_logs()
        self._ping()
        if self.trace is not None:
            self.trace.append((self.now(), self.world.pos[0].copy(), self.motors))

    def _place_on_floor(self) -> None:
        w = self.world
        z3 = np.zeros((1, 3))
        # place, not a write into pos: the onboard estimate and the delay rings start where the drone is
        w.place(np.array([0]), np.array([[*self.drone_start_m, FLOOR_REST_Z_M]]), z3, np.array([[0.0, 0.0, 0.0, 1.0]]),
                z3)  # fmt: skip
        self.target = w.pos[0].copy()

    def _resting_on_floor(self) -> bool:
        """On the floor, still and level, with no lift: the motors off, or an attitude setpoint's thrust
        below the hover thrust (``posCtlPid.thrustBase``). The firmware sends that thrust to the motors,
        which cannot lift the drone; the world's position controller, flying our floor target, would
        hover it in ground effect instead."""
        w = self.world
        no_lift = not self.motors or (self.mode == "attitude" and self.command_acc[2] < 0.0)
        return (no_lift and w.pos[0, 2] <= FLOOR_REST_Z_M + 0.005 and float(np.linalg.norm(w.vel[0])) < 0.05
                and float(w.tilt_rad[0]) < 0.05)  # fmt: skip

    def _step_world(self) -> None:
        w = self.world
        rest = self._resting_on_floor()
        before = (w.pos[0].copy(), w.quat[0].copy()) if rest else None
        w.motors_on[0] = self.motors
        w.status[0] = 0  # the emulator keeps flying; the flight code judges landings
        yaw = float(w.rpy[0, 2])  # steer the shorter way: the PID sees a wrapped yaw error
        w.target_yaw[0] = yaw + math.remainder(self.target_yaw_rad - yaw, 2 * math.pi)
        vel_before = w.vel[0].copy()
        w.step(self.target[None, :])
        if before is not None:  # motors off on the floor: the drone stays where it lies
            w.pos[0], w.quat[0] = before
            w.vel[0], w.omega[0] = 0.0, 0.0
        self._acc_world = (w.vel[0] - vel_before) * EMULATOR_HZ
        if not (np.isfinite(w.pos).all() and np.isfinite(w.vel).all() and np.isfinite(w.quat).all()):
            self.counters.resets += 1
            self._cut("state reset")
            self._place_on_floor()

    def _firmware_tick(self, dt: float) -> None:
        now = self.now()
        if not self.powered:
            return
        if self.estop_watchdog_s is not None and now - self.estop_watchdog_s > ESTOP_WATCHDOG_S and not self.locked:
            self._lock("emergency stop watchdog, 1 s without a notification")
        if self.motors:
            self.last_thrust_s = now
        if self.mode == "hl":
            self._tick_high_level(now)
        elif self.mode in ("low", "level", "velocity", "attitude") and self.motors:
            silent = now - self.last_setpoint_s
            if silent > CUT_AFTER_S:  # in flight the supervisor then locks the drone (free fall, locked)
                self._lock("setpoint watchdog, 2 s without setpoints")
            elif silent > LEVEL_AFTER_S and self.mode != "level":
                self._print("CMDR: no setpoint for 0.5 s, levelling out")
                self._level_out()
            elif self.mode in ("velocity", "attitude", "level"):
                self._tick_velocity(dt)

    def _tick_high_level(self, now: float) -> None:
        if self.link_lost and self.motors and not self._vanished_noted:
            # the firmware's high-level planner feeds the commander itself, so the setpoint watchdog
            # never fires: the drone flies its plan to the end and hovers there
            self._print("HL: client vanished, the high-level commander keeps flying")
            self._vanished_noted = True
        if self.hl_plan is not None:
            pos, yaw, done = fc.plan_point(self.hl_plan, now)
            self.target, self.target_yaw_rad = pos, yaw
            plan = self.hl_plan
            if done and plan.land:  # the high-level land ends with the motors off, once down (or 1 s late)
                if self.world.pos[0, 2] - plan.end[2] < 0.1 or now > plan.t0_s + plan.duration_s + 1.0:
                    self._cut("landed")
            elif done:
                self.hl_plan = None
        elif self.hl_traj is not None:
            traj, t0, scale, origin, yaw_offset, reverse = self.hl_traj
            t = (now - t0) / scale
            total = float(traj.durations_s.sum())
            pos, yaw, done = fc.trajectory_point(traj, total - t if reverse else t)
            if not (np.isfinite(pos).all() and math.isfinite(yaw)):
                self.counters.rejected += 1
                self.hl_traj = None
                return
            self.target, self.target_yaw_rad = self._clip_target(pos + origin), yaw + yaw_offset
            if done:
                self.hl_traj = None

    def _tick_velocity(self, dt: float) -> None:
        """Integrate the velocity (or attitude-implied acceleration) command into the position target."""
        if self.mode == "attitude":
            self.command_vel = np.clip(self.command_vel * (1 - 0.5 * dt) + self.command_acc * dt, -2.0, 2.0)
        elif self.mode == "level":  # level attitude: no horizontal force but drag, and z as it was
            self.command_vel[:2] *= 1 - 0.5 * dt
            if self.z_from_thrust:
                self.command_vel[2] = np.clip(self.command_vel[2] * (1 - 0.5 * dt) + self.command_acc[2] * dt, -2, 2)
        pos = self.world.pos[0]
        target = self.target + self.command_vel * dt
        # the target runs ahead of a drone that cannot keep up by at most this much (no wind-up)
        lead = VELOCITY_LEAD_S * max(1.0, float(np.abs(self.command_vel).max()))
        target = pos + np.clip(target - pos, -lead, lead)
        if self.command_z is not None:
            target[2] = self.command_z
        self.target = self._clip_target(target)
        self.target_yaw_rad += self.command_yawrate * dt

    def _ping(self) -> None:
        """A null packet to the client now and then, so that the kernel tells us when its port has closed."""
        now = self.now()
        if self.peer is not None and now - self._last_ping_s >= PING_PERIOD_S:
            self._last_ping_s = now
            self._send(crtp.LINKCTRL, 3, b"")

    def _stream_logs(self) -> None:
        now = self.now()
        values = None
        for block_id, block in list(self.blocks.items()):
            period = block.period_s
            if period is None or now < block.next_s:
                continue
            block.next_s = max(block.next_s + period, now + 0.5 * period)
            values = values or self._log_values()
            ts = int(now * 1000) & 0xFFFFFF
            payload = bytes([block_id]) + ts.to_bytes(3, "little")
            payload += b"".join(_pack_value(t, values[i], toc.LOG_FORMATS) for i, t in block.vars)
            self._send(crtp.LOGGING, crtp.LOG_CH_DATA, payload)

    # ------------------------------------------------------------------ views for the sim mocap
    def poses(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Drone position, drone quaternion [x, y, z, w], pad-top position, pad quaternion (true state)."""
        with self.lock:
            w = self.world
            pad_quat = rot_to_quat(w.pad.rot[0])
            return w.pos[0].copy(), w.quat[0].copy(), w.pad.pos[0].copy(), pad_quat
