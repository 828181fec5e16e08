"""Wind: the paper's stochastic training force and the impeller jet on the pad.

The training force follows the paper (eq. 1-2): an episode is windy with probability
``episode_prob``; in a windy episode each policy step carries a force with probability
``step_prob``, each world-frame component uniform in ``[-max_force_n, max_force_n]``, held for
that policy step. The impeller's jet force is computed inside the physics kernel every physics
step (:func:`tornadodrone.env.physics.jet_force`) from the geometry set here.
"""

from __future__ import annotations

import numpy as np

from tornadodrone.env import rng
from tornadodrone.profiles import ImpellerConfig, TrainingWindConfig

_EPISODE_STREAM = 60
_STEP_STREAM = 61


def draw_windy(seeds: np.ndarray, cfg: TrainingWindConfig | None) -> np.ndarray:
    """Which new episodes are windy: (k,) bool."""
    if cfg is None:
        return np.zeros(len(seeds), dtype=bool)
    return rng.uniform(seeds, 0, _EPISODE_STREAM) < cfg.episode_prob


def training_force(
    seeds: np.ndarray, step_k: np.ndarray, windy: np.ndarray, cfg: TrainingWindConfig | None
) -> np.ndarray:
    """Force [N, world] for policy step ``step_k`` of each episode: (n, 3)."""
    force = np.zeros((len(seeds), 3))
    if cfg is None or not windy.any():
        return force
    on = windy & (rng.uniform(seeds, step_k, _STEP_STREAM) < cfg.step_prob)
    for axis in range(3):
        f = rng.uniform(seeds, step_k, _STEP_STREAM + 1 + axis, -cfg.max_force_n, cfg.max_force_n)
        force[:, axis] = np.where(on, f, 0.0)
    return force


def impeller_geometry(cfg: ImpellerConfig) -> tuple[np.ndarray, np.ndarray]:
    """Nozzle position and unit jet direction in the pad frame (origin at the top centre)."""
    az = np.radians(cfg.azimuth_deg)
    origin = np.array([cfg.offset_m * np.cos(az), cfg.offset_m * np.sin(az), cfg.height_m])
    direction = np.array([-np.cos(az), -np.sin(az), 0.0])  # blowing across the pad centre
    return origin, direction
