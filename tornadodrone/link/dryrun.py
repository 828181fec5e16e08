"""The dry-run rig: an emulated Crazyflie on the flight URI and its mocap (sim or VRPN).

:class:`DryRun` resolves the emulator's scenario when built (a bad one is exit 2 before any
socket opens); :meth:`DryRun.start` binds the emulator (a port in use is exit 3) and starts the
mocap side, all registered on an :class:`~contextlib.ExitStack` so they stop on every path.
"""

from __future__ import annotations

import contextlib
import errno
import socket
from collections.abc import Callable
from urllib.parse import urlparse

from tornadodrone.errors import ExitCode
from tornadodrone.link.emulator import CrazyflieEmulator, Faults
from tornadodrone.link.errors import FlightError
from tornadodrone.link.mocap import MocapSource, MotionCaptureSource, SimMocap
from tornadodrone.link.vrpn_feeder import VrpnPoseFeeder
from tornadodrone.profiles import EnvConfig, FlightConfig, load_profile, resolve_one_scenario, with_controller

DEFAULT_VRPN_PORT = 3883


class DryRun:
    """The emulator and mocap for a flight config with an ``emulator`` block."""

    def __init__(self, cfg: FlightConfig) -> None:
        if cfg.emulator is None:
            raise ValueError("DryRun needs flight.emulator")
        self.cfg = cfg
        scenario = resolve_one_scenario(cfg.emulator.scenario, "flight.emulator.scenario")
        self.env: EnvConfig = with_controller(load_profile(scenario), cfg.controller, "flight.controller").env
        self.emulator: CrazyflieEmulator | None = None

    def _bind(self) -> CrazyflieEmulator:
        emu_cfg, url = self.cfg.emulator, urlparse(self.cfg.uri)
        f = emu_cfg.faults
        faults = Faults(silent_after_s=f.silent_after_s, close_after_s=f.close_after_s, low_battery=f.low_battery,
                        drop_prob=f.drop_prob)  # fmt: skip
        host, port = url.hostname or "127.0.0.1", url.port or 19850
        try:
            return CrazyflieEmulator(self.env, host, port, emu_cfg.drone_start_m, emu_cfg.seed, faults)
        except OSError as exc:
            why = "port in use" if exc.errno == errno.EADDRINUSE else (exc.strerror or str(exc))
            raise FlightError(f"{self.cfg.uri}: cannot start the emulator: {why}", ExitCode.CONNECT) from None

    def start(self, stack: contextlib.ExitStack) -> Callable[[], MocapSource]:
        """Bind and start the emulator (and the VRPN feeder); return the flight's mocap factory."""
        self.emulator = emu = stack.enter_context(self._bind())
        m, f, seed = self.cfg.mocap, self.cfg.emulator.faults, self.cfg.emulator.seed
        if m.type == "sim":
            return lambda: SimMocap(emu, m.rate_hz, m.noise_m, f.mocap_pause_after_s, seed)
        port = int(m.host.rsplit(":", 1)[1]) if ":" in m.host else DEFAULT_VRPN_PORT
        try:
            feeder = VrpnPoseFeeder(emu, port, m.drone_body, m.pad_body, m.rate_hz, m.noise_m, f.mocap_pause_after_s,
                                    f.mocap_omit_pad, seed, f.mocap_freeze_after_s)  # fmt: skip
        except (OSError, RuntimeError) as exc:
            raise FlightError(f"mocap: {exc}", ExitCode.MOCAP_LOST) from None
        stack.callback(feeder.close)
        return lambda: MotionCaptureSource(m.type, m.host, m.drone_body, m.pad_body, m.connect_timeout_s)


def free_port(host: str = "127.0.0.1") -> int:
    """A port on ``host`` that is free for both UDP and TCP right now (VRPN uses both).

    For dry runs and tests on a shared machine, where fixed port numbers collide between runs.
    """
    while True:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as udp:
            udp.bind((host, 0))
            port = udp.getsockname()[1]
            with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as tcp:
                try:
                    tcp.bind((host, port))
                except OSError:
                    continue
                return port
