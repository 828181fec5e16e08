"""Counter-based random numbers: a draw is a pure function of (episode seed, counter, stream).

Each drone's episode is then the same whatever batch it runs in and whichever drones reset
beside it, which is what makes a scenario's episode ``k`` reproducible on its own. The mixer
is SplitMix64 over numpy ``uint64`` arrays (wrapping arithmetic, vectorised).
"""

from __future__ import annotations

import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_C1 = np.uint64(0xBF58476D1CE4E5B9)
_C2 = np.uint64(0x94D049BB133111EB)
_STREAM = np.uint64(0xD1B54A32D192ED03)


def _mix(z: np.ndarray) -> np.ndarray:
    z = (z ^ (z >> np.uint64(30))) * _C1
    z = (z ^ (z >> np.uint64(27))) * _C2
    return z ^ (z >> np.uint64(31))


def uniform(seed: np.ndarray, counter: np.ndarray | int, stream: int, low=0.0, high=1.0) -> np.ndarray:
    """Uniform draws in [low, high), one per seed: shape ``seed.shape``."""
    with np.errstate(over="ignore"):
        z = _mix(
            seed.astype(np.uint64) * _GOLDEN
            + np.asarray(counter, dtype=np.uint64) * _STREAM
            + np.uint64(stream) * _C2
        )
        z = _mix(z)
    u = (z >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)
    return low + (high - low) * u


def normal(seed: np.ndarray, counter: np.ndarray | int, stream: int) -> np.ndarray:
    """Standard normal draws (Box-Muller), one per seed."""
    u1 = uniform(seed, counter, stream)
    u2 = uniform(seed, counter, stream + 7919)
    return np.sqrt(-2.0 * np.log1p(-u1)) * np.cos(2.0 * np.pi * u2)
