"""Metrics on constructed data with known answers."""

import math

import numpy as np
import pandas as pd
import pytest

from tornadodrone.evaluation import metrics


def test_wilson_interval_known_values():
    lo, hi = metrics.wilson_interval(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)
    lo, hi = metrics.wilson_interval(100, 100)
    assert hi == pytest.approx(1.0) and lo == pytest.approx(0.9630, abs=1e-4)


def test_perfectly_correlated_velocities_read_one():
    t = np.linspace(0, 10, 300)
    pad = np.stack([0.3 * np.sin(t), 0.2 * np.cos(t), 0 * t], axis=1)
    assert metrics.velocity_correlation(2 * pad + 0.1, pad) == pytest.approx(1.0)
    assert metrics.velocity_correlation(-pad, pad) == pytest.approx(-1.0)
    assert math.isnan(metrics.velocity_correlation(pad, np.zeros_like(pad)))  # static pad: undefined


def test_velocity_snap_finds_the_largest_jump():
    vel = np.zeros((100, 3))
    vel[60:, 0] = 1.2  # a 1.2 m/s jump at step 60
    assert metrics.velocity_snap(vel, 15) == pytest.approx(1.2)


def test_wind_recognition_splits_segments():
    t = np.linspace(0, 6, 600)
    target = np.stack([np.sin(t), np.cos(t), t / 6], axis=1)
    windy = (t > 2) & (t < 4)
    rng = np.random.default_rng(0)
    actual = target.copy()
    actual[windy] += rng.normal(0, 0.5, (windy.sum(), 3))  # the wind pushes it off its plan
    rec = metrics.wind_recognition(actual, target, windy)
    assert rec["x_no_wind"] == pytest.approx(1.0) and rec["z_no_wind"] == pytest.approx(1.0)
    assert rec["x_wind"] < 0.9 and rec["z_wind"] < 0.5


def test_summary_precision_counts_only_successes():
    df = pd.DataFrame({
        "outcome": ["success", "success", "crash", "timeout"], "crash": ["", "", "floor", ""],
        "touchdown_offset_cm": [3.0, 5.0, 20.0, np.nan], "touchdown_speed_mps": [0.3, 0.5, 2.0, np.nan],
        "touchdown_tilt_deg": [1.0, 2.0, 40.0, np.nan], "time_to_land_s": [4.0, 6.0, 3.0, np.nan],
        "velocity_correlation": [0.5, np.nan, 0.1, 0.2], "velocity_snap_mps": [0.4, 0.6, 1.8, 0.2],
    })  # fmt: skip
    s = metrics.summarize(df, {})
    assert s["success_rate"] == 0.5 and s["successes"] == 2
    assert s["precision_cm"] == {"mean": 4.0, "std": pytest.approx(np.sqrt(2)), "min": 3.0}
    assert s["crashes"] == {"floor": 1}
    assert s["velocity_correlation"]["median"] == pytest.approx(0.2)


def test_rotation_matrices_become_scalar_last_quaternions_half_turns_included():
    from scipy.spatial.transform import Rotation

    from tornadodrone.env.world import rot_to_quat

    half_turn_x = np.diag([1.0, -1.0, -1.0])  # trace -1: no w to divide by
    assert rot_to_quat(half_turn_x) == pytest.approx([1.0, 0.0, 0.0, 0.0], abs=1e-12)
    for q in Rotation.random(50, random_state=3).as_quat(canonical=True):
        assert rot_to_quat(Rotation.from_quat(q).as_matrix()) == pytest.approx(q, abs=1e-9)
    assert rot_to_quat(np.eye(3))[3] == pytest.approx(1.0)


def test_pearson_of_a_constant_series_is_nan_without_a_warning():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert math.isnan(metrics.pearson(np.ones(10), np.arange(10.0)))
    assert metrics.pearson(np.arange(10.0), 3 * np.arange(10.0) + 1) == pytest.approx(1.0)
