"""The paper's tables, recomputed from per-episode data (never copied from summaries)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from tornadodrone.evaluation import metrics
from tornadodrone.profiles import SCENARIOS
from tornadodrone.report import paper
from tornadodrone.report.runs import EvalRun

ORDER = [s.upper() for s in SCENARIOS]
WIND_SCENARIOS = ["SPL-WD-4500", "SPL-WD-8500", "LMPL-WD-4500", "LMPL-WD-8500"]


def _scenarios(runs: list[EvalRun]) -> list[str]:
    names = {n for r in runs for n in r.scenarios}
    return [s for s in ORDER if s in names] + sorted(names - set(ORDER))


def _fmt(x: float | None, nd: int = 2) -> str:
    return "" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{nd}f}"


def success_table(runs: list[EvalRun]) -> pd.DataFrame:
    """Table I: success rate [%] with 95 % Wilson interval per run; paper reference columns."""
    rows = []
    for name in _scenarios(runs):
        row = {"scenario": name}
        for r in runs:
            ep = r.scenarios.get(name)
            if ep is None:
                row[f"{r.label} success %"] = row[f"{r.label} 95% CI"] = ""
                continue
            k, n = int((ep.episodes["outcome"] == "success").sum()), len(ep.episodes)
            lo, hi = metrics.wilson_interval(k, n)
            row[f"{r.label} success %"] = _fmt(100 * k / n, 1)
            row[f"{r.label} 95% CI"] = f"{100 * lo:.1f}-{100 * hi:.1f}"
        agent, base = paper.SUCCESS.get(name, (None, None))
        row["paper agent %"], row["paper EKF+PID %"] = _fmt(agent, 2), _fmt(base, 2)
        rows.append(row)
    return pd.DataFrame(rows)


def _precision(ep: pd.DataFrame) -> tuple[float, float, float]:
    v = ep.loc[ep["outcome"] == "success", "touchdown_offset_cm"].dropna().to_numpy(float)
    if len(v) == 0:
        return (math.nan, math.nan, math.nan)
    return (v.mean(), v.std(ddof=1) if len(v) > 1 else 0.0, v.min())


def precision_table(runs: list[EvalRun]) -> pd.DataFrame:
    """Table II: touchdown offset [cm] of successful landings, mean and std per run."""
    rows = []
    for name in _scenarios(runs):
        row = {"scenario": name}
        for r in runs:
            mean, std, _ = _precision(r.scenarios[name].episodes) if name in r.scenarios else (math.nan,) * 3
            row[f"{r.label} mean cm"], row[f"{r.label} std cm"] = _fmt(mean), _fmt(std)
        ref = paper.PRECISION.get(name)
        row["paper agent mean/std cm"] = f"{ref[0]:.2f} / {ref[1]:.2f}" if ref else ""
        row["paper EKF+PID mean/std cm"] = f"{ref[2]:.2f} / {ref[3]:.2f}" if ref else ""
        rows.append(row)
    return pd.DataFrame(rows)


def precision_wind_table(runs: list[EvalRun]) -> pd.DataFrame:
    """Table III: precision under wind [cm], min / mean / std per run."""
    rows = []
    for name in [s for s in _scenarios(runs) if s in WIND_SCENARIOS or "-WD-" in s]:
        row = {"scenario": name}
        for r in runs:
            mean, std, lo = _precision(r.scenarios[name].episodes) if name in r.scenarios else (math.nan,) * 3
            row[f"{r.label} min cm"] = _fmt(lo)
            row[f"{r.label} mean cm"], row[f"{r.label} std cm"] = _fmt(mean), _fmt(std)
        ref = paper.PRECISION_WIND.get(name)
        row["paper agent min/mean/std cm"] = " / ".join(f"{x:.2f}" for x in ref) if ref else ""
        rows.append(row)
    return pd.DataFrame(rows)


_STATS = ("mean", "median", "std", "min", "max")


def _five(v: np.ndarray) -> tuple[float, ...]:
    if len(v) == 0:
        return (math.nan,) * 5
    return (v.mean(), float(np.median(v)), v.std(ddof=1) if len(v) > 1 else 0.0, v.min(), v.max())


def correlation_table(runs: list[EvalRun]) -> pd.DataFrame:
    """Table IV: per-episode drone-vs-pad velocity Pearson: mean/median/std/min/max per run.

    A run whose episodes have no correlation (a still pad has no velocity to follow) has no row.
    """
    rows = []
    for name in _scenarios(runs):
        for r in runs:
            if name not in r.scenarios:
                continue
            v = r.scenarios[name].episodes["velocity_correlation"].dropna().to_numpy(float)
            if len(v) == 0:
                continue
            stats = {k: _fmt(x, 4) for k, x in zip(_STATS, _five(v), strict=True)}
            rows.append({"scenario": name, "run": r.label, "episodes": len(v), **stats})
        ref = paper.CORRELATION.get(name)
        if ref:
            stats = {k: f"{x:.4f}" for k, x in zip(_STATS, ref, strict=True)}
            rows.append({"scenario": name, "run": "paper agent (real flight)", "episodes": "", **stats})
    return pd.DataFrame(rows)


def wind_recognition_table(runs: list[EvalRun]) -> pd.DataFrame:
    """Pearson between actual and predicted (target) position per axis, wind vs no-wind steps."""
    rows = []
    for name in _scenarios(runs):
        for r in runs:
            if name not in r.scenarios:
                continue
            sc = r.scenarios[name]
            tr = sc.traces()
            act = tr["active"]
            windy = np.linalg.norm(tr["wind_force"], axis=2) > metrics.WIND_THRESHOLD_N
            rec = metrics.wind_recognition(tr["drone_pos"][act], tr["target"][act], windy[act])
            rows.append({"scenario": name, "run": r.label, "wind steps": int(windy[act].sum()),
                         **{k: _fmt(v, 3) for k, v in rec.items()}})  # fmt: skip
    return pd.DataFrame(rows)


def to_markdown(df: pd.DataFrame) -> str:
    """A GitHub markdown table (no extra dependency); a sentence when there is nothing to tabulate."""
    if df.empty:
        return "No scenario of these runs belongs in this table.\n"
    cols = [str(c) for c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for _, row in df.iterrows():
        lines.append("| " + " | ".join("" if pd.isna(v) else str(v) for v in row.tolist()) + " |")
    return "\n".join(lines) + "\n"


TIDY_COLUMNS = ["run", "scenario", "metric", "value", "ci_low", "ci_high"]


def _tidy_run_rows(r: EvalRun, name: str) -> list[dict]:
    ep = r.scenarios[name].episodes
    k, n = int((ep["outcome"] == "success").sum()), len(ep)
    rows = [("episodes", float(n), None, None), ("success_rate", k / n if n else math.nan,
            *metrics.wilson_interval(k, n))]  # fmt: skip
    v = ep.loc[ep["outcome"] == "success", "touchdown_offset_cm"].dropna().to_numpy(float)
    mean, std, lo = _precision(ep)
    half = 1.96 * std / math.sqrt(len(v)) if len(v) > 1 else math.nan  # normal-approximation CI of the mean
    rows += [("precision_mean_cm", mean, mean - half, mean + half), ("precision_std_cm", std, None, None),
             ("precision_min_cm", lo, None, None)]  # fmt: skip
    corr = ep["velocity_correlation"].dropna().to_numpy(float)
    rows += [(f"velocity_correlation_{s}", x, None, None) for s, x in zip(_STATS, _five(corr), strict=True)]
    tr = r.scenarios[name].traces()
    act = tr["active"]
    windy = np.linalg.norm(tr["wind_force"], axis=2) > metrics.WIND_THRESHOLD_N
    rec = metrics.wind_recognition(tr["drone_pos"][act], tr["target"][act], windy[act])
    rows += [(f"wind_recognition_{key}", val, None, None) for key, val in rec.items()]
    return [{"run": r.label, "scenario": name, "metric": m, "value": val, "ci_low": lo_, "ci_high": hi_}
            for m, val, lo_, hi_ in rows]  # fmt: skip


def _paper_rows(name: str) -> list[dict]:
    agent, base = paper.SUCCESS.get(name, (None, None))
    a_mean = a_std = b_mean = b_std = a_min = None
    if name in paper.PRECISION:
        a_mean, a_std, b_mean, b_std = paper.PRECISION[name]
    if name in paper.PRECISION_WIND:
        a_min, a_mean, a_std = paper.PRECISION_WIND[name]
    values = {
        "paper agent (real flight)": {"success_rate": agent, "precision_mean_cm": a_mean, "precision_std_cm": a_std,
                                      "precision_min_cm": a_min},
        "paper EKF+PID (real flight)": {"success_rate": base, "precision_mean_cm": b_mean, "precision_std_cm": b_std},
    }  # fmt: skip
    rows = []
    for run, metrics_ in values.items():
        for metric, value in metrics_.items():
            if value is not None:
                value = value / 100 if metric == "success_rate" else value  # the paper prints percent
                rows.append({"run": run, "scenario": name, "metric": metric, "value": value})
    return rows


def tidy_results(runs: list[EvalRun]) -> pd.DataFrame:
    """Every number of the tables in long format: one row per run, scenario and metric.

    Columns ``run, scenario, metric, value, ci_low, ci_high``: values and 95 % interval bounds
    are numbers (empty where undefined); fractions are 0-1, units are in the metric name. The
    paper's real-flight figures are rows with ``run`` = ``paper ... (real flight)``.
    """
    rows = []
    for name in _scenarios(runs):
        for r in runs:
            if name in r.scenarios:
                rows += _tidy_run_rows(r, name)
        rows += _paper_rows(name)
    return pd.DataFrame(rows, columns=TIDY_COLUMNS).astype({"value": float, "ci_low": float, "ci_high": float})
