"""Evaluate a controller of your own in a paper scenario: `python examples/own_controller.py [--episodes 50]`.

A controller turns a batch of measurements into PID target positions (the ``Controller``
protocol of ``tornadodrone.evaluation.runner``). This one flies over where the pad is measured
now, comes down once within 10 cm of it, and aims under the pad top for the last few
centimetres. ``run_scenario`` flies it in one batched world and returns the summary that
``tornado eval`` prints; give ``out_dir`` to write a run folder ``tornado report`` reads.
"""

from __future__ import annotations

import argparse

import numpy as np

from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.profiles import load_profile, resolve_profile


class OverThePad:
    """Aim over the measured pad; descend within ``radius_m`` of it."""

    name = "over-the-pad"

    def __init__(self, n: int, dt_s: float, radius_m: float = 0.1) -> None:
        self.n, self.dt_s, self.radius_m = n, dt_s, radius_m

    def reset(self, mask: np.ndarray, m) -> None:
        pass  # no memory between steps

    def targets(self, m, active: np.ndarray | None = None) -> np.ndarray:
        rel = m.pad_pos - m.drone_pos  # (n, 3) [m]
        close = np.hypot(rel[:, 0], rel[:, 1]) < self.radius_m
        height = np.where(close, -0.2, 0.35)  # [m] above the pad top: approach, then push under it
        return np.column_stack([m.pad_pos[:, 0], m.pad_pos[:, 1], m.pad_pos[:, 2] + height])

    def describe(self) -> dict:
        return {"name": self.name, "radius_m": self.radius_m}


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", default="spl")
    ap.add_argument("--episodes", type=int, default=50)
    args = ap.parse_args()
    profile = load_profile(resolve_profile(args.scenario, "scenarios"))
    result = run_scenario(profile, lambda n, dt_s: OverThePad(n, dt_s), episodes=args.episodes, seed=1)
    s = result.summary
    print(f"{profile.name}: success {100 * s['success_rate']:.1f} % of {s['episodes']}, "
          f"touchdown offset {s['precision_cm']['mean']:.2f} cm, outcomes {s['outcomes']}")
