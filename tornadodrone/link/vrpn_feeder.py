"""Publish the emulated drone's and pad's poses on a real VRPN server (``build/vrpn/vrpn_feeder``).

The server is VRPN's own ``vrpn_Tracker_Server`` (built from the sources in the ``motioncapture``
sdist by ``tools/build_vrpn_feeder.sh``); this class starts it and writes poses to its stdin at
``rate_hz``, so a dry run's mocap goes through the same VRPN protocol a Vicon bridge speaks.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import threading
import time
from pathlib import Path

import numpy as np

from tornadodrone.link.emulator import CrazyflieEmulator

FEEDER = Path(__file__).resolve().parents[2] / "build" / "vrpn" / "vrpn_feeder"  # where `make vrpn` builds it
FEEDER_ENV = "TORNADO_VRPN_FEEDER"


def feeder_path() -> Path:
    """The VRPN feeder to run: ``$TORNADO_VRPN_FEEDER``, else a checkout's ``build/vrpn/vrpn_feeder``,
    else ``vrpn_feeder`` on ``PATH`` (an installed wheel has no checkout). Raises FileNotFoundError."""
    given = os.environ.get(FEEDER_ENV)
    if given:
        if not Path(given).is_file():
            raise FileNotFoundError(f"{given}: no VRPN feeder there (${FEEDER_ENV})")
        return Path(given)
    if FEEDER.is_file():
        return FEEDER
    on_path = shutil.which("vrpn_feeder")
    if on_path:
        return Path(on_path)
    raise FileNotFoundError(f"{FEEDER}: VRPN feeder not built (in a checkout: make vrpn; else put vrpn_feeder "
                            f"on PATH or set ${FEEDER_ENV})")  # fmt: skip


class VrpnPoseFeeder:
    def __init__(self, emulator: CrazyflieEmulator, port: int, drone_body: str = "cf", pad_body: str = "pad",
                 rate_hz: float = 100.0, noise_m: float = 0.001, pause_after_s: float | None = None,
                 omit_pad: bool = False, seed: int = 0, freeze_after_s: float | None = None) -> None:  # fmt: skip
        feeder = feeder_path()
        self.freeze_after_s = freeze_after_s
        self.emu, self.names, self.period = emulator, (drone_body, pad_body), 1.0 / rate_hz
        self.noise, self.pause_after_s, self.omit_pad = noise_m, pause_after_s, omit_pad
        self._rng = np.random.default_rng(seed)
        self.proc = subprocess.Popen([str(feeder), str(port)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, text=True)  # fmt: skip
        line = self.proc.stdout.readline().strip()
        if not line.startswith("ready"):
            self.proc.kill()
            raise RuntimeError(f"vrpn_feeder on port {port} did not start ({line or 'no output'})")
        self._stop = threading.Event()
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._pump, daemon=True)
        self._thread.start()

    def _pump(self) -> None:
        next_t, text = time.monotonic(), ""
        while not self._stop.is_set():
            age_s = time.monotonic() - self._t0
            paused = self.pause_after_s is not None and age_s >= self.pause_after_s
            frozen = self.freeze_after_s is not None and age_s >= self.freeze_after_s and bool(text)
            if not paused:
                if not frozen:  # a frozen tracker sends what it last had, over and over
                    pos, quat, pad, pad_quat = self.emu.poses()
                    n = self._rng.normal(0.0, self.noise, 6)
                    lines = [(self.names[0], pos + n[:3], quat)]
                    if not self.omit_pad:
                        lines.append((self.names[1], pad + n[3:], pad_quat))
                    text = "".join(f"{name} {' '.join(f'{v:.6f}' for v in (*p, *q))}\n" for name, p, q in lines)
                try:
                    self.proc.stdin.write(text)
                    self.proc.stdin.flush()
                except (BrokenPipeError, ValueError):
                    return
            next_t += self.period
            time.sleep(max(0.0, next_t - time.monotonic()))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        try:
            self.proc.stdin.write("quit\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, ValueError):
            pass
        try:
            self.proc.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            self.proc.kill()
