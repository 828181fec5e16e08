"""Metrics of paper section V.B, as pure functions of per-episode records and traces."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

WIND_THRESHOLD_N = 1e-4  # a step is "windy" when the wind force on the drone exceeds this
SNAP_WINDOW_S = 0.5


def wilson_interval(successes: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a success rate (scipy's ``binomtest``); NaN without episodes."""
    if n == 0:
        return (math.nan, math.nan)
    import scipy.stats  # here: about 0.7 s to import, which a command refusing bad input should not pay

    ci = scipy.stats.binomtest(int(successes), int(n)).proportion_ci(confidence_level=level, method="wilson")
    return (float(ci.low), float(ci.high))


def pearson(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation of two equal-length series (scipy); NaN if either is constant or too short."""
    a, b = np.asarray(a, float).ravel(), np.asarray(b, float).ravel()
    if len(a) < 3 or np.ptp(a) < 1e-12 or np.ptp(b) < 1e-12:  # scipy warns and returns NaN; say it quietly
        return math.nan
    import scipy.stats

    return float(scipy.stats.pearsonr(a, b).statistic)


def velocity_correlation(drone_vel: np.ndarray, pad_vel: np.ndarray) -> float:
    """Pearson between drone and pad horizontal velocity (x and y series joined): (T, 3) each."""
    return pearson(drone_vel[:, :2].T.ravel(), pad_vel[:, :2].T.ravel())


def velocity_snap(vel: np.ndarray, window_steps: int) -> float:
    """Largest change of the drone's velocity vector within ``window_steps`` [m/s]: (T, 3)."""
    if len(vel) <= window_steps:
        return float(np.linalg.norm(vel[-1] - vel[0])) if len(vel) > 1 else 0.0
    return float(np.linalg.norm(vel[window_steps:] - vel[:-window_steps], axis=1).max())


def wind_recognition(actual: np.ndarray, target: np.ndarray, windy: np.ndarray) -> dict[str, float]:
    """Pearson between actual and predicted (target) position per axis, in wind and no-wind steps.

    Args:
        actual: (T, 3) drone position after each step [m]; target: (T, 3) the target issued
            for that step [m]; windy: (T,) bool.
    """
    out = {}
    for k, axis in enumerate("xyz"):
        out[f"{axis}_wind"] = pearson(actual[windy, k], target[windy, k])
        out[f"{axis}_no_wind"] = pearson(actual[~windy, k], target[~windy, k])
    return out


def _stats(values: pd.Series) -> dict[str, float]:
    v = values.dropna().to_numpy(float)
    if len(v) == 0:
        return {"mean": math.nan, "median": math.nan, "std": math.nan, "min": math.nan, "max": math.nan}
    return {"mean": v.mean(), "median": float(np.median(v)), "std": v.std(ddof=1) if len(v) > 1 else 0.0,
            "min": v.min(), "max": v.max()}  # fmt: skip


def summarize(episodes: pd.DataFrame, wind_rec: dict[str, float]) -> dict:
    """Scenario summary from the per-episode table (see ``tornadodrone.runfolder.EPISODE_COLUMNS``)."""
    n = len(episodes)
    ok = episodes["outcome"] == "success"
    k = int(ok.sum())
    lo, hi = wilson_interval(k, n)
    landed = episodes[ok]
    prec = _stats(landed["touchdown_offset_cm"])
    return {
        "episodes": n,
        "successes": k,
        "success_rate": k / n if n else math.nan,
        "success_ci95": [lo, hi],
        "outcomes": episodes["outcome"].value_counts().to_dict(),
        "crashes": episodes.loc[episodes["outcome"] == "crash", "crash"].value_counts().to_dict(),
        "precision_cm": {"mean": prec["mean"], "std": prec["std"], "min": prec["min"]},
        "rest_offset_cm": _stats(landed.get("rest_offset_cm", pd.Series(dtype=float))),
        "velocity_correlation": _stats(episodes["velocity_correlation"]),
        "wind_recognition": wind_rec,
        "velocity_snap_mps": _stats(episodes["velocity_snap_mps"]),
        "touchdown_speed_mps": _stats(landed["touchdown_speed_mps"]),
        "touchdown_tilt_deg": _stats(landed["touchdown_tilt_deg"]),
        "time_to_land_s": _stats(landed["time_to_land_s"]),
    }
