"""The Crazyflie boundary: every cflib call, and the unit and sign conversions at that edge.

Inside TornadoDrone: SI units, radians, quaternions scalar-last ``[qx, qy, qz, qw]``, world
frame. At this edge (cflib ``crazyflie/commander.py``, ``extpos.py``, the firmware's
``stateEstimate`` log group): the estimator logs roll, pitch, yaw and gyro in degrees, with the
legacy inverted pitch sign; ``send_position_setpoint`` takes yaw in degrees; ``send_extpose``
takes ``x, y, z, qx, qy, qz, qw``.

:class:`CrazyflieLink` is the only class that imports cflib; the flight loop talks to the
:class:`Link` protocol, so a test can hand it a fake.
"""

from __future__ import annotations

import logging
import math
import re
import socket
import threading
from dataclasses import dataclass, field
from typing import Protocol
from urllib.parse import urlparse

import numpy as np

from tornadodrone.errors import BadInputError, ExitCode
from tornadodrone.link.clock import Clock
from tornadodrone.link.errors import FlightError
from tornadodrone.paths import cflib_cache_dir

# cflib's radio URI: radio://<dongle>/<channel>/<datarate>[/<address>] (cflib crtp/radiodriver.py)
_RADIO_URI = re.compile(r"^radio://[0-9A-Za-z]+(/\d{1,3}(/(250K|1M|2M)(/[0-9A-Fa-f]{10})?)?)?/?(\?.*)?$")


def check_uri(uri: str, resolve: bool = True) -> tuple[str, int] | None:
    """Validate a link URI before anything starts; return ``(host, port)`` for ``udp://``.

    Args:
        resolve: also look a ``udp://`` host up (``False``: the URI's form only).

    Raises:
        BadInputError: the URI is malformed (exit 2).
        FlightError: a ``udp://`` host that does not resolve (exit 3).
    """
    if not uri.isprintable() or any(c.isspace() for c in uri):
        raise BadInputError(f"flight.uri: {uri!r}: spaces or control characters")
    if uri.startswith("radio://"):
        parts = uri.split("?")[0].split("/")
        channel_ok = len(parts) < 4 or not parts[3].isdigit() or int(parts[3]) <= 125  # Crazyradio: channels 0-125
        if not _RADIO_URI.match(uri) or not channel_ok:
            raise BadInputError(f"flight.uri: {uri!r} is not radio://<dongle>/<channel>/<250K|1M|2M>[/<address>]")
        return None
    if uri.startswith("usb://"):
        return None
    if not uri.startswith("udp://"):
        raise BadInputError(f"flight.uri: {uri!r}: unknown scheme (radio://, usb:// or udp://host:port)")
    try:
        url = urlparse(uri)
        port = url.port
    except ValueError:  # urllib: 'Invalid IPv6 URL', 'Port could not be cast...', 'Port out of range 0-65535'
        url, port = urlparse("udp://"), -1
    if not url.hostname or port is None or not 0 < port < 65536:
        raise BadInputError(f"flight.uri: {uri!r} is not udp://host:port with a port in 1-65535")
    if ":" in url.hostname:  # cflib's UDP driver opens an IPv4 socket
        raise BadInputError(f"flight.uri: {uri}: an IPv6 address; cflib's UDP link is IPv4 (use 127.0.0.1 or an "
                            "IPv4 host)")  # fmt: skip
    if not resolve:
        return url.hostname, port
    try:
        socket.getaddrinfo(url.hostname, port, socket.AF_INET, socket.SOCK_DGRAM)
    except (OSError, UnicodeError):  # UnicodeError: a label IDNA cannot encode (empty, over 63 characters)
        raise FlightError(f"flight.uri: {uri}: unknown host {url.hostname!r}", ExitCode.CONNECT) from None
    return url.hostname, port


@dataclass
class LinkState:
    """The latest onboard estimate, as the log blocks deliver it (SI units, radians)."""

    pos_m: np.ndarray = field(default_factory=lambda: np.zeros(3))  # (3,) [m, world]
    vel_mps: np.ndarray = field(default_factory=lambda: np.zeros(3))  # (3,) [m/s, world]
    rpy_rad: np.ndarray = field(default_factory=lambda: np.zeros(3))  # (3,) roll, pitch, yaw [rad]
    gyro_radps: np.ndarray = field(default_factory=lambda: np.zeros(3))  # (3,) body rates [rad/s]
    vbat_v: float | None = None  # battery voltage [V]; None until the first battery block
    motor_pwm: np.ndarray = field(default_factory=lambda: np.zeros(4))  # (4,) motor commands m1..m4 [0-65535]
    acc_g: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))  # (3,) specific force [g, body]
    last_log_s: float = -math.inf  # flight-clock time of the last log packet [s]


class Link(Protocol):
    """What the flight loop needs from a Crazyflie."""

    state: LinkState

    def connect(self, timeout_s: float) -> None: ...
    def arm(self) -> None: ...
    def takeoff(self, height_m: float, duration_s: float) -> None: ...
    def land(self, height_m: float, duration_s: float) -> None: ...
    def hl_stop(self) -> None: ...
    def send_extpose(self, pos_m: np.ndarray, quat_xyzw: np.ndarray) -> None: ...
    def send_position(self, target_m: np.ndarray, yaw_rad: float = 0.0) -> None: ...
    def notify_setpoint_stop(self) -> None: ...
    def stop_motors(self) -> None: ...
    def emergency_stop(self) -> None: ...
    def close(self) -> None: ...


# A log packet carries 26 bytes of data: six floats per block.
_LOG_BLOCKS = {
    "posvel": (10, ["stateEstimate.x", "stateEstimate.y", "stateEstimate.z",
                    "stateEstimate.vx", "stateEstimate.vy", "stateEstimate.vz"]),
    "attitude": (10, ["stateEstimate.roll", "stateEstimate.pitch", "stateEstimate.yaw",
                      "gyro.x", "gyro.y", "gyro.z"]),
    "battery": (100, ["pm.vbat"]),
    "motors": (10, ["motor.m1", "motor.m2", "motor.m3", "motor.m4"]),  # for the flight log (NanoBench layout)
    "acc": (10, ["acc.x", "acc.y", "acc.z"]),
}  # fmt: skip  (name: (period [ms], variables))


def decode_log(state: LinkState, block: str, data: dict[str, float]) -> None:
    """Write one log block's values into ``state`` in SI units (degrees -> radians, pitch sign)."""
    if block == "posvel":
        state.pos_m = np.array([data[f"stateEstimate.{k}"] for k in "xyz"])
        state.vel_mps = np.array([data[f"stateEstimate.v{k}"] for k in "xyz"])
    elif block == "attitude":
        # the firmware logs pitch with the legacy inverted sign
        r, p, y = (data[f"stateEstimate.{k}"] for k in ("roll", "pitch", "yaw"))
        state.rpy_rad = np.radians([r, -p, y])
        state.gyro_radps = np.radians([data[f"gyro.{k}"] for k in "xyz"])
    elif block == "battery":
        state.vbat_v = data["pm.vbat"]
    elif block == "motors":
        state.motor_pwm = np.array([data[f"motor.m{k}"] for k in range(1, 5)])
    elif block == "acc":
        state.acc_g = np.array([data[f"acc.{k}"] for k in "xyz"])


SUPERVISOR_LOCKED_BIT = 6  # supervisor.info: the drone is locked until a reboot (firmware supervisor.c)
SUPERVISOR_ASKS = 3  # asks for the supervisor's bitfield before going on without it


class CrazyflieLink:
    """A Crazyflie behind cflib on ``uri``; the log callbacks stamp :attr:`state` with ``clock``."""

    def __init__(self, uri: str, clock: Clock, controller: str = "crazyflie-pid") -> None:
        self.uri, self.clock, self.controller = uri, clock, controller
        self.state = LinkState()
        self._cf = None

    def connect(self, timeout_s: float) -> None:
        """Open the link and start the log blocks; cflib's ``open_link`` has no deadline, this has.

        Raises:
            FlightError: no Crazyflie answered within ``timeout_s`` (exit 3).
        """
        import cflib.crtp
        from cflib.crazyflie import Crazyflie

        cflib.crtp.init_drivers()
        logging.getLogger("cflib.crazyflie.toccache").setLevel(logging.ERROR)  # a read-only cache folder is no error
        # cflib logs a failed open (no Crazyradio dongle) with its traceback, then reports it through
        # connection_failed, which becomes our one-line error below.
        logging.getLogger("cflib.crazyflie").setLevel(logging.CRITICAL)
        cache = cflib_cache_dir()
        self._cf = Crazyflie(rw_cache=None if cache is None else str(cache))
        ready, failed = threading.Event(), []
        self._cf.fully_connected.add_callback(lambda uri: ready.set())
        self._cf.connection_failed.add_callback(lambda uri, msg: (failed.append(msg), ready.set()))
        try:
            self._cf.open_link(self.uri)
        except Exception as exc:  # noqa: BLE001 - cflib raises bare Exception for a missing dongle
            why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise FlightError(f"{self.uri}: cannot open the link ({why})", ExitCode.CONNECT) from None
        if not ready.wait(timeout_s) or failed:
            why = str(failed[0]).splitlines()[0] if failed and str(failed[0]) else ""
            if why.startswith("Couldn't load link driver: "):  # no Crazyradio dongle, a USB driver missing
                raise FlightError(f"{self.uri}: cannot open the link ({why.split(': ', 1)[1]})", ExitCode.CONNECT)
            why = f" ({why})" if why else ""
            raise FlightError(f"{self.uri}: no Crazyflie answered within {timeout_s:.1f} s{why}", ExitCode.CONNECT)
        if self._locked():
            raise FlightError(f"{self.uri}: the Crazyflie is locked (an emergency stop, a setpoint watchdog cut or "
                              f"a disarm in flight before); restart it", ExitCode.EMERGENCY_STOP)  # fmt: skip
        if self.controller == "crazyflie-pid":  # the firmware's controllerPid (stabilizer.c: 1 = PID, 0 = auto)
            self._cf.param.set_value("stabilizer.controller", "1")
        self._start_logs()

    def _locked(self) -> bool:
        """The supervisor's locked bit (``supervisor.info`` bit 6): set, the firmware runs no motor until a
        reboot. False where cflib or the firmware predates the supervisor port, or the bitfield does not come."""
        sup = getattr(self._cf, "supervisor", None)
        if sup is None or not hasattr(sup, "read_bitfield") or self._cf.platform.get_protocol_version() < 12:
            return False
        for _ in range(SUPERVISOR_ASKS):  # cflib waits 0.2 s for the answer and reads none as 0, never a real state
            bits = int(sup.read_bitfield())
            if bits:
                return bool(bits >> SUPERVISOR_LOCKED_BIT & 1)
        return False

    def _start_logs(self) -> None:
        from cflib.crazyflie.log import LogConfig

        for name, (period_ms, names) in _LOG_BLOCKS.items():
            conf = LogConfig(name, period_in_ms=period_ms)
            for v in names:
                conf.add_variable(v, "float")
            conf.data_received_cb.add_callback(self._on_log)
            self._cf.log.add_config(conf)
            conf.start()

    def _on_log(self, _ts: int, data: dict, conf) -> None:
        self.state.last_log_s = self.clock.now()
        decode_log(self.state, conf.name, data)

    def arm(self) -> None:
        self._cf.supervisor.send_arming_request(True)

    def takeoff(self, height_m: float, duration_s: float) -> None:
        self._cf.high_level_commander.takeoff(height_m, duration_s)

    def land(self, height_m: float, duration_s: float) -> None:
        self._cf.high_level_commander.land(height_m, duration_s)

    def hl_stop(self) -> None:
        self._cf.high_level_commander.stop()

    def send_extpose(self, pos_m: np.ndarray, quat_xyzw: np.ndarray) -> None:
        p, q = pos_m, quat_xyzw
        self._cf.extpos.send_extpose(float(p[0]), float(p[1]), float(p[2]),
                                     float(q[0]), float(q[1]), float(q[2]), float(q[3]))  # fmt: skip

    def send_position(self, target_m: np.ndarray, yaw_rad: float = 0.0) -> None:
        t = target_m
        self._cf.commander.send_position_setpoint(float(t[0]), float(t[1]), float(t[2]), math.degrees(yaw_rad))

    def notify_setpoint_stop(self) -> None:
        self._cf.commander.send_notify_setpoint_stop()

    def stop_motors(self) -> None:
        self._cf.commander.send_stop_setpoint()

    def emergency_stop(self) -> None:
        self._cf.supervisor.send_emergency_stop()

    def close(self) -> None:
        if self._cf is not None:
            # cflib's latency ping thread must end before the socket closes: a ping sent on the closed
            # socket raises its link error in that thread, which then tries to join itself.
            stats = getattr(self._cf, "link_statistics", None)  # an older cflib has none
            if stats is not None:
                stats.stop()
            self._cf.close_link()
