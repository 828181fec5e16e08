"""Motion-capture sources for flight. A source returns the latest frame, or None when none is new.

Quaternions are scalar-last ``[qx, qy, qz, qw]``, positions [m, world].
"""

from __future__ import annotations

import time
from typing import NamedTuple, Protocol

import numpy as np

from tornadodrone.link.emulator import CrazyflieEmulator


class MocapFrame(NamedTuple):
    t_s: float  # monotonic time the frame was taken
    drone_pos: np.ndarray  # (3,)
    drone_quat: np.ndarray  # (4,)
    pad_pos: np.ndarray  # (3,) centre of the pad's top face
    pad_quat: np.ndarray  # (4,)


class MocapSource(Protocol):
    def read(self) -> MocapFrame | None: ...

    def close(self) -> None: ...


class SimMocap:
    """Poses of the emulated drone and pad, with Gaussian noise, at ``rate_hz``.

    ``pause_after_s`` makes it stop delivering frames (a dropout) that many seconds after creation.
    """

    def __init__(self, emulator: CrazyflieEmulator, rate_hz: float = 100.0, noise_m: float = 0.001,
                 pause_after_s: float | None = None, seed: int = 0) -> None:  # fmt: skip
        self.emu, self.period, self.noise = emulator, 1.0 / rate_hz, noise_m
        self.pause_after_s = pause_after_s
        self._rng = np.random.default_rng(seed)
        self._t0 = time.monotonic()
        self._last = -np.inf

    def read(self) -> MocapFrame | None:
        now = time.monotonic()
        if self.pause_after_s is not None and now - self._t0 >= self.pause_after_s:
            return None
        if now - self._last < self.period:
            return None
        self._last = now
        pos, quat, pad, pad_quat = self.emu.poses()
        n = self._rng.normal(0.0, self.noise, 6)
        return MocapFrame(now, pos + n[:3], quat, pad + n[3:], pad_quat)

    def close(self) -> None:
        pass
