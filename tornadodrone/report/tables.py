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


BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 0  # each interval draws from a fresh numpy default_rng(BOOTSTRAP_SEED): reproducible, order-free
BOOTSTRAP_CHUNK = 4_000_000  # resampled values held in memory at once (32 MB of float64)


def _resampled_means(v: np.ndarray, rng: np.random.Generator, resamples: int) -> np.ndarray:
    """Means of ``resamples`` bootstrap resamples of ``v`` (drawn with replacement, same size): (resamples,)."""
    n = len(v)
    rows = max(1, BOOTSTRAP_CHUNK // max(n, 1))
    means = [v[rng.integers(0, n, size=(min(rows, resamples - start), n))].mean(axis=1)
             for start in range(0, resamples, rows)]  # fmt: skip
    return np.concatenate(means)


def paired_bootstrap_ci(diff: np.ndarray, resamples: int = BOOTSTRAP_RESAMPLES, level: float = 0.95,
                        seed: int = BOOTSTRAP_SEED) -> tuple[float, float]:  # fmt: skip
    """Percentile bootstrap interval of the mean of per-pair differences ``diff`` (units of ``diff``).

    The pairs are resampled with replacement, ``resamples`` times; NaN bounds for fewer than 2 pairs.
    """
    d = np.asarray(diff, dtype=float)
    if len(d) < 2:
        return (math.nan, math.nan)
    means = _resampled_means(d, np.random.default_rng(seed), resamples)
    lo, hi = np.percentile(means, [50 * (1 - level), 50 * (1 + level)])
    return (float(lo), float(hi))


def unpaired_bootstrap_ci(a: np.ndarray, b: np.ndarray, resamples: int = BOOTSTRAP_RESAMPLES, level: float = 0.95,
                          seed: int = BOOTSTRAP_SEED) -> tuple[float, float]:  # fmt: skip
    """Percentile bootstrap interval of ``mean(a) - mean(b)``, each sample resampled on its own.

    NaN bounds when either sample has fewer than 2 values.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if len(a) < 2 or len(b) < 2:
        return (math.nan, math.nan)
    rng = np.random.default_rng(seed)
    means = _resampled_means(a, rng, resamples) - _resampled_means(b, rng, resamples)
    lo, hi = np.percentile(means, [50 * (1 - level), 50 * (1 + level)])
    return (float(lo), float(hi))


def winner(lo: float, hi: float, lower_wins: bool) -> str:
    """``agent``, ``baseline`` or ``tie`` from the interval of agent - baseline; ``n/a`` without an interval.

    A side wins only where the interval excludes zero: for a lower-is-better metric (offset) an
    interval below zero is the agent's, for a higher-is-better one (success) an interval above zero.
    """
    if math.isnan(lo) or math.isnan(hi):
        return "n/a"
    if hi < 0:
        return "agent" if lower_wins else "baseline"
    if lo > 0:
        return "baseline" if lower_wins else "agent"
    return "tie"


def _keyed(ep: pd.DataFrame) -> pd.DataFrame:
    """``ep`` with a ``pair_key`` column: the episode seed, plus its occurrence count when a seed repeats."""
    seed = ep["seed"].astype(str)
    return ep.assign(pair_key=seed + "#" + ep.groupby(seed).cumcount().astype(str))


def pair_episodes(agent: pd.DataFrame, baseline: pd.DataFrame) -> pd.DataFrame:
    """Episodes of two runs that share an episode seed, one row per pair (columns suffixed ``_a`` / ``_b``).

    The same episode seed draws the same episode (pad motion, wind, start), so each pair flew one
    episode. Episodes of runs pooled over several evaluation seeds pair the same way; an empty
    frame means the runs share no episode.
    """
    cols = ["pair_key", "seed", "outcome", "touchdown_offset_cm"]
    return _keyed(agent)[cols].merge(_keyed(baseline)[cols], on="pair_key", suffixes=("_a", "_b"))


COMPARISON_COLUMNS = [
    "scenario", "agent_run", "baseline_run", "pairing", "agent_episodes", "baseline_episodes",
    "agent_success_pct", "baseline_success_pct", "success_diff_pp", "success_diff_ci_low", "success_diff_ci_high",
    "success_winner", "agent_landed", "baseline_landed", "agent_offset_cm", "baseline_offset_cm", "offset_diff_cm",
    "offset_diff_ci_low", "offset_diff_ci_high", "winner",
]  # fmt: skip


def _landed(ep: pd.DataFrame) -> np.ndarray:
    ok = (ep["outcome"] == "success").to_numpy() & ep["touchdown_offset_cm"].notna().to_numpy()
    return ep["touchdown_offset_cm"].to_numpy(float)[ok]


def compare_episodes(agent: pd.DataFrame, baseline: pd.DataFrame) -> dict:
    """One scenario, agent against baseline, from the two runs' ``episodes.csv`` frames.

    Paired by episode seed where the runs share seeds (episodes without a partner are left out);
    otherwise unpaired. Success [%] and its difference [percentage points] over the compared
    episodes; touchdown offset [cm] and its difference over the pairs where both landed (unpaired:
    over each run's own landings). Differences are agent - baseline, with 95 % percentile
    bootstrap intervals; ``winner`` (offset, lower wins) and ``success_winner`` name a side only
    where the interval excludes zero.
    """
    pairs = pair_episodes(agent, baseline)
    if len(pairs):
        ok_a = (pairs["outcome_a"] == "success").to_numpy()
        ok_b = (pairs["outcome_b"] == "success").to_numpy()
        off_a = pairs["touchdown_offset_cm_a"].to_numpy(float)
        off_b = pairs["touchdown_offset_cm_b"].to_numpy(float)
        both = ok_a & ok_b & ~np.isnan(off_a) & ~np.isnan(off_b)
        d_success = 100.0 * (ok_a.astype(float) - ok_b.astype(float))
        d_offset = off_a[both] - off_b[both]
        n = len(pairs)
        pairing = "by seed" if n == len(agent) == len(baseline) else f"by seed ({n} of {len(agent)} / {len(baseline)})"
        row = {"pairing": pairing, "agent_episodes": n, "baseline_episodes": n,
               "agent_success_pct": 100.0 * ok_a.mean(), "baseline_success_pct": 100.0 * ok_b.mean(),
               "success_diff_pp": float(d_success.mean()),
               "agent_landed": int(both.sum()), "baseline_landed": int(both.sum()),
               "agent_offset_cm": float(off_a[both].mean()) if both.any() else math.nan,
               "baseline_offset_cm": float(off_b[both].mean()) if both.any() else math.nan,
               "offset_diff_cm": float(d_offset.mean()) if both.any() else math.nan}  # fmt: skip
        s_lo, s_hi = paired_bootstrap_ci(d_success)
        o_lo, o_hi = paired_bootstrap_ci(d_offset)
    else:
        ok_a = 100.0 * (agent["outcome"] == "success").to_numpy(float)
        ok_b = 100.0 * (baseline["outcome"] == "success").to_numpy(float)
        land_a, land_b = _landed(agent), _landed(baseline)
        mean_a = float(land_a.mean()) if len(land_a) else math.nan
        mean_b = float(land_b.mean()) if len(land_b) else math.nan
        row = {"pairing": "unpaired (no shared episode seed)", "agent_episodes": len(ok_a),
               "baseline_episodes": len(ok_b),
               "agent_success_pct": float(ok_a.mean()) if len(ok_a) else math.nan,
               "baseline_success_pct": float(ok_b.mean()) if len(ok_b) else math.nan,
               "agent_landed": len(land_a), "baseline_landed": len(land_b),
               "agent_offset_cm": mean_a, "baseline_offset_cm": mean_b, "offset_diff_cm": mean_a - mean_b}  # fmt: skip
        row["success_diff_pp"] = row["agent_success_pct"] - row["baseline_success_pct"]
        s_lo, s_hi = unpaired_bootstrap_ci(ok_a, ok_b)
        o_lo, o_hi = unpaired_bootstrap_ci(land_a, land_b)
    row.update(success_diff_ci_low=s_lo, success_diff_ci_high=s_hi, success_winner=winner(s_lo, s_hi, False),
               offset_diff_ci_low=o_lo, offset_diff_ci_high=o_hi, winner=winner(o_lo, o_hi, True))  # fmt: skip
    return row


def _agents_and_references(runs: list[EvalRun]) -> tuple[list[EvalRun], list[EvalRun]]:
    """The agent runs, and what they are compared with: baseline, law-alone, ablation and pure-DRL runs.

    An offset-mode agent run (the paper's formulation) is a reference where a residual-mode agent run
    is there to compare with it; on its own it is an agent, compared with the baseline.
    """
    evals = [r for r in runs if r.kind == "eval" and not r.is_reference]
    beside_residual = any(r.action_mode == "residual" for r in evals)
    pure = [r for r in evals if beside_residual and r.action_mode == "offset"]
    agents = [r for r in evals if not (beside_residual and r.action_mode == "offset")]
    return agents, [r for r in runs if r.is_reference] + pure


def _winner_name(reference: EvalRun) -> str | None:
    """What a winning reference is called where it is not a baseline run (None: ``baseline``)."""
    if reference.is_law:
        return "law"
    if reference.is_ablation:
        return "ablation"
    return None if reference.is_reference else "pure-drl"  # an agent run as a reference: the pure-DRL one


def has_comparison(runs: list[EvalRun]) -> bool:
    """True when the runs hold an agent run and a reference to compare it with (baseline, law alone, ablation)."""
    agents, references = _agents_and_references(runs)
    return bool(agents and references)


def comparison_table(runs: list[EvalRun]) -> pd.DataFrame:
    """Agent against each reference: one row per scenario both runs have and per (agent run, reference run) pair.

    A reference is a baseline run, a law-alone run (``eval --zero-residual``), an ablation
    (``eval --guidance``) or, beside a residual-mode agent, an offset-mode agent (the paper's
    pure-DRL formulation); the ``baseline_*`` columns hold the reference, and a law-alone,
    ablation or pure-DRL reference that wins is named ``law``, ``ablation`` or ``pure-drl``, not
    ``baseline``. Numbers, not text (see :func:`compare_episodes` for each column and its unit;
    the columns are :data:`COMPARISON_COLUMNS`); :func:`comparison_display` makes the markdown.
    """
    agents, references = _agents_and_references(runs)
    rows = []
    for name in _scenarios(runs):
        for a in agents:
            for b in references:
                if name in a.scenarios and name in b.scenarios:
                    row = compare_episodes(a.scenarios[name].episodes, b.scenarios[name].episodes)
                    other = _winner_name(b)
                    if other:  # "what the network adds" / "what the change costs": name the other side
                        row = {**row, "winner": row["winner"].replace("baseline", other),
                               "success_winner": row["success_winner"].replace("baseline", other)}  # fmt: skip
                    rows.append({"scenario": name, "agent_run": a.label, "baseline_run": b.label, **row})
    return pd.DataFrame(rows, columns=COMPARISON_COLUMNS)


def _interval(value: float, lo: float, hi: float, nd: int) -> str:
    if math.isnan(value):
        return ""
    sign = f"{value:+.{nd}f}"
    return sign if math.isnan(lo) else f"{sign} [{lo:+.{nd}f}, {hi:+.{nd}f}]"


def _counts(a: int, b: int) -> str:
    return str(a) if a == b else f"{a} / {b}"


def comparison_display(df: pd.DataFrame) -> pd.DataFrame:
    """The comparison table as text for markdown: each difference with its 95 % interval in brackets.

    The other side is the ``reference``: a baseline run, the agent's law alone, an ablation, or a pure-DRL agent.
    """
    rows = []
    for _, r in df.iterrows():
        rows.append({
            "scenario": r["scenario"], "agent": r["agent_run"], "reference": r["baseline_run"], "pairing": r["pairing"],
            "episodes": _counts(r["agent_episodes"], r["baseline_episodes"]),
            "agent success %": _fmt(r["agent_success_pct"], 1),
            "reference success %": _fmt(r["baseline_success_pct"], 1),
            "success diff pp [95% CI]": _interval(r["success_diff_pp"], r["success_diff_ci_low"],
                                                  r["success_diff_ci_high"], 1),
            "success winner": r["success_winner"],
            "landed": _counts(r["agent_landed"], r["baseline_landed"]),
            "agent offset cm": _fmt(r["agent_offset_cm"]), "reference offset cm": _fmt(r["baseline_offset_cm"]),
            "offset diff cm [95% CI]": _interval(r["offset_diff_cm"], r["offset_diff_ci_low"],
                                                 r["offset_diff_ci_high"], 2),
            "winner": r["winner"],
        })  # fmt: skip
    return pd.DataFrame(rows)


COMPARISON_NOTE = (
    f"Differences are agent - reference (a baseline; the agent's law alone from `eval --zero-residual`: what "
    f"the network adds; or an offset-mode agent, the paper's pure-DRL formulation: what the law adds): "
    f"success in percentage points, touchdown offset in cm over the episodes "
    f"both landed. Episodes are paired by episode seed (the same seed flies the same episode); the interval is a "
    f"95 % percentile bootstrap over the pairs ({BOOTSTRAP_RESAMPLES} resamples; where `pairing` says unpaired, "
    f"over each run's episodes on their own). `winner` (offset, lower wins) "
    f"and `success winner` name a side only where the interval excludes zero, else tie."
)


def to_markdown(df: pd.DataFrame) -> str:
    """A GitHub markdown table; a sentence when there is nothing to tabulate.

    Our own, not ``DataFrame.to_markdown``: that one needs ``tabulate``, a dependency for what
    these few lines do.
    """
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
