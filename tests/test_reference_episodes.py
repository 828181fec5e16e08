"""Seeded reference episodes of the `ideal` realism: the drone's new imperfection stages, off, change nothing.

``tests/data/reference_ideal.csv`` holds the baseline's episodes of three scenarios flown with the
`ideal` realism. The kernel's onboard estimator, airframe errors, disturbance and touchdown
stages are all off there, so these episodes must come out the same to the last bit. Regenerate
the file (only when the world is meant to change) with ``python tests/test_reference_episodes.py``.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.profiles import load_profile, parse_profile

REFERENCE = Path(__file__).parent / "data" / "reference_ideal.csv"
PROFILES = Path(__file__).parent.parent / "profiles" / "scenarios"
SCENARIOS = ("spl", "lmpl", "ctl")
COLUMNS = ["outcome", "touchdown_offset_cm", "touchdown_speed_mps", "time_to_land_s", "velocity_snap_mps"]
# The baseline's crazyflie-pid constants the reference was flown with: fixed here, so that re-tuning the
# scenarios' baseline (make tune-baseline) leaves this a check of the world alone.
REFERENCE_BASELINE = {"lookahead_s": 0.55, "descend_radius_m": 0.1, "descend_lookahead_s": 0.05, "descend_step_m": 0.15,
                      "final_push_m": 0.2, "max_step_speed_s": 0.8, "settle_speed_mps": 0.3}  # fmt: skip


def reference_episodes(episodes: int = 12, seed: int = 1) -> pd.DataFrame:
    rows = []
    for name in SCENARIOS:
        data = load_profile(PROFILES / f"{name}.yaml").model_dump(mode="json", exclude_unset=True)
        data["env"]["realism"] = "ideal"
        profile = parse_profile(data)
        baseline = profile.baseline.model_copy(update=REFERENCE_BASELINE)
        r = run_scenario(profile, lambda n, dt, b=baseline: EkfPidBaseline(n, dt, b), episodes, seed)
        rows.append(r.episodes[COLUMNS].assign(scenario=name))
    return pd.concat(rows, ignore_index=True)


@pytest.mark.slow
def test_ideal_episodes_reproduce_the_reference_exactly():
    expected = pd.read_csv(REFERENCE)
    got = reference_episodes()
    assert got["outcome"].tolist() == expected["outcome"].tolist()
    for col in COLUMNS[1:]:
        assert got[col].to_numpy().tolist() == pytest.approx(expected[col].to_numpy().tolist(), abs=0, nan_ok=True), col


if __name__ == "__main__":
    reference_episodes().to_csv(REFERENCE, index=False, float_format="%.17g")
    print(f"wrote {REFERENCE}")
