"""A Crazyflie emulator speaking CRTP over UDP, for dry runs through unmodified cflib.

It answers cflib's real connect sequence (link probe, protocol version, log and param TOCs
with the variables TornadoDrone uses, memory count, parameter reads), flies a one-drone numpy
:class:`~tornadodrone.env.world.World` in real time with the onboard PID on the setpoints it
receives (generic commander position setpoints, high-level take-off and land), streams log
blocks back, and follows the firmware's rules: motors spin only when armed; 0.5 s without
setpoints levels the drone (holds position here), 2 s cuts the motors; a stop setpoint or an
emergency stop cuts them at once.

Faults to inject (:class:`Faults`): go silent, close the port, low battery, drop packets.
"""

from __future__ import annotations

import socket
import struct
import threading
import time
from dataclasses import dataclass

import numpy as np

from tornadodrone.env import crazyflie as cf
from tornadodrone.env.world import World, quat_to_rpy, rot_to_quat
from tornadodrone.link import crtp
from tornadodrone.profiles import EnvConfig

# (group, name) of the log variables, all float; order is the TOC order.
LOG_VARS = [
    ("stateEstimate", n) for n in ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw")
] + [("gyro", "x"), ("gyro", "y"), ("gyro", "z"), ("pm", "vbat")]
# (group, name, type id, value) of the parameters.
PARAMS = [
    ("commander", "enHighLevel", crtp.PARAM_UINT8, 1),
    ("stabilizer", "estimator", crtp.PARAM_UINT8, 2),
    ("stabilizer", "controller", crtp.PARAM_UINT8, 1),
    ("locSrv", "extQuatStdDev", crtp.PARAM_FLOAT, 0.05),
]
_PARAM_FMT = {crtp.PARAM_UINT8: "<B", crtp.PARAM_FLOAT: "<f"}
LEVEL_AFTER_S = 0.5  # firmware: no setpoint for this long -> level (here: hold position)
CUT_AFTER_S = 2.0  # firmware: no setpoint for this long -> motors off
EMULATOR_HZ = 120  # physics advances in 1/120 s chunks; log blocks go out at up to this rate


@dataclass
class Faults:
    """Faults the emulator injects, each from ``*_after_s`` seconds after start (None: never)."""

    silent_after_s: float | None = None  # stop answering and streaming (link alive, peer mute)
    close_after_s: float | None = None  # close the UDP port
    low_battery: bool = False  # report 3.6 V
    drop_prob: float = 0.0  # drop this fraction of incoming packets


class CrazyflieEmulator:
    """Emulated Crazyflie on ``udp://host:port`` flying a one-drone World in real time.

    Args:
        env: the world (pad motion, wind, realism) the drone flies in; ``env.physics_hz`` must
            be a multiple of 120.
        drone_start_m: where the drone sits on the floor before take-off (x, y) [m].
        seed: episode seed of the world (pad path, wind).
    """

    def __init__(
        self,
        env: EnvConfig,
        host: str = "127.0.0.1",
        port: int = 19850,
        drone_start_m: tuple[float, float] = (-1.0, 0.0),
        seed: int = 0,
        faults: Faults | None = None,
    ) -> None:
        self.env = env.model_copy(update={"policy_hz": EMULATOR_HZ})
        self.addr = (host, port)
        self.faults = faults or Faults()
        World(self.env, n=1).step(np.zeros((1, 3)))  # compile the kernel before the real-time threads start
        self.world = World(self.env, n=1, cut_motors=False)
        self.world.reset(seeds=np.array([seed], dtype=np.uint64))
        self.world.pos[0] = [*drone_start_m, cf.COLLISION_HEIGHT_M / 2]
        self.world.target[0] = self.world.pos[0]
        self.lock = threading.RLock()
        self.armed = False
        self.motors = False
        self.mode = "idle"  # idle | low (position setpoints) | hl (high-level) | level
        self.target = self.world.pos[0].copy()
        self.hl_plan: tuple[np.ndarray, np.ndarray, float, float, bool] | None = None  # start, end, t0, T, stop
        self.last_setpoint_s = 0.0
        self.last_extpose_s: float | None = None
        self.extpose: tuple[float, ...] | None = None
        self.battery_v = 3.6 if self.faults.low_battery else 4.1
        self.params = {i: p[3] for i, p in enumerate(PARAMS)}
        self.blocks: dict[int, dict] = {}
        self.peer: tuple[str, int] | None = None
        self.setpoints_received = 0
        self._rng = np.random.default_rng(seed)
        self._stop = threading.Event()
        self._t0 = time.monotonic()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(self.addr)
        self.sock.settimeout(0.02)
        self._threads = [threading.Thread(target=self._rx_loop, daemon=True),
                         threading.Thread(target=self._sim_loop, daemon=True)]  # fmt: skip

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> CrazyflieEmulator:
        self._t0 = time.monotonic()
        for t in self._threads:
            t.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        for t in self._threads:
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

    # ------------------------------------------------------------------ wire
    def _send(self, port: int, channel: int, data: bytes) -> None:
        if self.peer is None or self._fault(self.faults.silent_after_s) or self._fault(self.faults.close_after_s):
            return
        try:
            self.sock.sendto(bytes([crtp.header(port, channel)]) + data, self.peer)
        except OSError:
            pass

    def _rx_loop(self) -> None:
        while not self._stop.is_set():
            if self._fault(self.faults.close_after_s):
                self.sock.close()
                return
            try:
                data, peer = self.sock.recvfrom(64)
            except TimeoutError:
                continue
            except OSError:
                return
            if not data or self._fault(self.faults.silent_after_s):
                continue
            if self.faults.drop_prob and self._rng.random() < self.faults.drop_prob:
                continue
            self.peer = peer
            with self.lock:
                self._handle(data[0], data[1:])

    def _handle(self, head: int, data: bytes) -> None:  # noqa: C901 - one branch per CRTP port
        if head == 0xFF:  # null packet / scan probe
            self._send(crtp.LINKCTRL, 3, b"")
            return
        port, ch = crtp.split_header(head)
        if port == crtp.LINKCTRL and ch == 1:
            self._send(crtp.LINKCTRL, 1, b"Bitcraze Crazyflie")
        elif port == crtp.PLATFORM and ch == 1 and data[:1] == b"\x00":
            self._send(crtp.PLATFORM, 1, bytes([0, crtp.PROTOCOL_VERSION]))
        elif port == crtp.LOGGING:
            self._handle_log(ch, data)
        elif port == crtp.PARAM:
            self._handle_param(ch, data)
        elif port == crtp.MEM and ch == crtp.MEM_CH_INFO and data[:1] == bytes([crtp.MEM_INFO_NBR]):
            self._send(crtp.MEM, crtp.MEM_CH_INFO, bytes([crtp.MEM_INFO_NBR, 0]))
        elif port == crtp.COMMANDER_GENERIC:
            self._handle_setpoint(ch, data)
        elif port == crtp.COMMANDER and len(data) >= 14:
            if struct.unpack("<fffH", data[:14])[3] == 0:  # rpyt with zero thrust: cflib's close_link
                self._cut()
        elif port == crtp.SETPOINT_HL:
            self._handle_hl(data)
        elif port == crtp.LOCALIZATION and ch == crtp.LOC_CH_GENERIC and data[:1] == bytes([crtp.LOC_EXT_POSE]):
            self.extpose = struct.unpack("<7f", data[1:29])
            self.last_extpose_s = self.now()
        elif port == crtp.SUPERVISOR:
            self._handle_supervisor(ch, data)

    @staticmethod
    def _toc_reply(cmd: int, entries: list[tuple[int, str, str]], data: bytes) -> bytes | None:
        if cmd == crtp.TOC_INFO_V2:
            crc = sum((i + 1) * sum(f"{g}.{n}{t}".encode()) for i, (t, g, n) in enumerate(entries)) & 0xFFFFFFFF
            return struct.pack("<BHIBB", cmd, len(entries), crc, 16, 128)
        if cmd == crtp.TOC_ITEM_V2 and len(data) >= 3:
            idx = data[1] | data[2] << 8
            if idx < len(entries):
                t, g, n = entries[idx]
                return bytes([cmd, data[1], data[2], t]) + f"{g}\0{n}\0".encode()
        return None

    def _handle_log(self, ch: int, data: bytes) -> None:
        cmd = data[0] if data else -1
        if ch == crtp.LOG_CH_TOC:
            reply = self._toc_reply(cmd, [(crtp.LOG_FLOAT, g, n) for g, n in LOG_VARS], data)
            if reply:
                self._send(crtp.LOGGING, crtp.LOG_CH_TOC, reply)
        elif ch == crtp.LOG_CH_SETTINGS:
            block = data[1] if len(data) > 1 else 0
            if cmd in (crtp.LOG_CREATE_BLOCK_V2, crtp.LOG_APPEND_BLOCK_V2):
                if cmd == crtp.LOG_CREATE_BLOCK_V2:
                    self.blocks[block] = {"vars": [], "period_s": None, "next_s": 0.0}
                body = data[2:]
                for k in range(0, len(body) - 2, 3):
                    self.blocks[block]["vars"].append(body[k + 1] | body[k + 2] << 8)
                self._send(crtp.LOGGING, ch, bytes([cmd, block, 0]))
            elif cmd == crtp.LOG_START and block in self.blocks:
                self.blocks[block]["period_s"] = max(data[2], 1) * 0.01
                self._send(crtp.LOGGING, ch, bytes([cmd, block, 0]))
            elif cmd in (crtp.LOG_STOP, crtp.LOG_DELETE_BLOCK):
                if block in self.blocks:
                    self.blocks[block]["period_s"] = None
                    if cmd == crtp.LOG_DELETE_BLOCK:
                        del self.blocks[block]
                self._send(crtp.LOGGING, ch, bytes([cmd, block, 0]))
            elif cmd == crtp.LOG_RESET:
                self.blocks.clear()
                self._send(crtp.LOGGING, ch, bytes([cmd, 0, 0]))

    def _handle_param(self, ch: int, data: bytes) -> None:
        if ch == crtp.PARAM_CH_TOC:
            reply = self._toc_reply(data[0], [(t, g, n) for g, n, t, _ in PARAMS], data)
            if reply:
                self._send(crtp.PARAM, ch, reply)
        elif ch == crtp.PARAM_CH_READ and len(data) >= 2:
            idx = data[0] | data[1] << 8
            if idx in self.params:
                fmt = _PARAM_FMT[PARAMS[idx][2]]
                self._send(crtp.PARAM, ch, data[:2] + b"\0" + struct.pack(fmt, self.params[idx]))
        elif ch == crtp.PARAM_CH_WRITE and len(data) >= 2:
            idx = data[0] | data[1] << 8
            if idx in self.params:
                self.params[idx] = struct.unpack(_PARAM_FMT[PARAMS[idx][2]], data[2:])[0]
                self._send(crtp.PARAM, ch, data)

    def _handle_setpoint(self, ch: int, data: bytes) -> None:
        if ch == 0 and data[:1] == bytes([crtp.SETPOINT_POSITION]) and len(data) >= 17:
            x, y, z, _yaw = struct.unpack("<4f", data[1:17])
            self.target = np.array([x, y, z])
            self.mode, self.hl_plan = "low", None
            self.last_setpoint_s = self.now()
            self.setpoints_received += 1
            if self.armed:
                self.motors = True
        elif ch == 0 and data[:1] == bytes([crtp.SETPOINT_STOP]):
            self._cut()
        elif ch == 1 and data[:1] == bytes([crtp.META_NOTIFY_SETPOINT_STOP]):
            self.mode = "hl"  # high-level commander takes over, holding where the drone is
            self.target = self.world.pos[0].copy()
            self.last_setpoint_s = self.now()

    def _handle_hl(self, data: bytes) -> None:
        cmd = data[0] if data else -1
        if cmd in (crtp.HL_TAKEOFF_2, crtp.HL_LAND_2) and len(data) >= 15:
            _, _, height, _yaw, _cur, duration = struct.unpack("<BBff?f", data[:15])
            start = self.world.pos[0].copy()
            end = np.array([start[0], start[1], height])
            land = cmd == crtp.HL_LAND_2
            self.hl_plan = (start, end, self.now(), max(duration, 0.1), land)
            self.mode = "hl"
            self.last_setpoint_s = self.now()
            if self.armed and not land:
                self.motors = True
        elif cmd == crtp.HL_STOP:
            self._cut()

    def _handle_supervisor(self, ch: int, data: bytes) -> None:
        cmd = data[0] if data else -1
        if ch == crtp.SUP_CH_COMMAND and cmd == crtp.SUP_ARM:
            self.armed = bool(data[1]) if len(data) > 1 else False
            if not self.armed:
                self._cut()
            self._send(crtp.SUPERVISOR, ch, bytes([cmd | 0x80, 1, int(self.armed)]))
        elif ch == crtp.SUP_CH_COMMAND and cmd == crtp.SUP_EMERGENCY_STOP:
            self._cut()
            self.armed = False
        elif ch == crtp.SUP_CH_INFO and cmd == crtp.SUP_GET_STATE:
            bits = (1 << 0) | (int(self.armed) << 1) | (int(self.motors) << 4)
            self._send(crtp.SUPERVISOR, ch, bytes([cmd | 0x80]) + struct.pack("<H", bits))

    def _cut(self) -> None:
        self.motors = False
        self.mode, self.hl_plan = "idle", None

    # ------------------------------------------------------------------ simulation
    def _sim_loop(self) -> None:
        dt = 1.0 / EMULATOR_HZ
        next_t = time.monotonic()
        while not self._stop.is_set():
            with self.lock:
                self._firmware_tick()
                self.world.motors_on[0] = self.motors
                self.world.status[0] = 0  # the emulator keeps flying; the flight code judges landings
                self.world.step(self.target[None, :])
                self._stream_logs()
            next_t += dt
            sleep = next_t - time.monotonic()
            if sleep > 0:
                time.sleep(sleep)
            else:
                next_t = time.monotonic()

    def _firmware_tick(self) -> None:
        now = self.now()
        if self.mode == "hl" and self.hl_plan is not None:
            start, end, t0, duration, land = self.hl_plan
            s = min(1.0, (now - t0) / duration)
            self.target = start + (end - start) * s
            if land and s >= 1.0 and self.world.pos[0, 2] - end[2] < 0.03:
                self._cut()  # the high-level land ends with the motors off
        elif self.mode in ("low", "level") and self.motors:
            silent = now - self.last_setpoint_s
            if silent > CUT_AFTER_S:
                self._cut()
            elif silent > LEVEL_AFTER_S and self.mode == "low":
                self.mode = "level"
                self.target = self.world.pos[0].copy()

    def _log_values(self) -> list[float]:
        w = self.world
        rpy = np.degrees(quat_to_rpy(w.quat)[0])
        gyro = np.degrees(w.omega[0])
        return [*w.pos[0], *w.vel[0], rpy[0], -rpy[1], rpy[2], *gyro, self.battery_v]  # firmware pitch sign

    def _stream_logs(self) -> None:
        now = self.now()
        values = None
        for block_id, block in self.blocks.items():
            period = block["period_s"]
            if period is None or now < block["next_s"]:
                continue
            block["next_s"] = max(block["next_s"] + period, now + 0.5 * period)
            values = values or self._log_values()
            ts = int(now * 1000) & 0xFFFFFF
            payload = bytes([block_id]) + ts.to_bytes(3, "little")
            payload += b"".join(struct.pack("<f", values[v]) for v in block["vars"] if v < len(values))
            self._send(crtp.LOGGING, crtp.LOG_CH_DATA, payload)

    # ------------------------------------------------------------------ views for the sim mocap
    def poses(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Drone position, drone quaternion [x, y, z, w], pad-top position, pad quaternion (true state)."""
        with self.lock:
            w = self.world
            pad_quat = rot_to_quat(w.pad.rot[0])
            return w.pos[0].copy(), w.quat[0].copy(), w.pad.pos[0].copy(), pad_quat
