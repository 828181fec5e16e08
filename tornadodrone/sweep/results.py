"""A sweep folder's results, from its trials' training run folders (no Ray needed).

Sweep folder layout::

    sweep.yaml            the resolved sweep profile (its ``base`` points at base.yaml)
    base.yaml             the resolved base training profile
    trials/<trial_id>/    trial.json (id, seed, parameters) and train/, the trial's training run folder
    ray/                  Tune's experiment state (pickled: --resume removes it unread)
    trials.csv, .md       one row per trial: parameters, final success and offset, wall time, steps/s
    seeds.csv, .md        per parameter set, over seeds: mean, std, 95 % CI, IQM
    best.safetensors      the best trial's best actor (success, then offset)
    sweep.json            the best trial, counts, wall time
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd

from tornadodrone import jsonfile
from tornadodrone.errors import BadInputError

# An offset never outweighs one success point: score = success - min(offset, cap) / 1e4 with
# offsets in cm below the cap, and one episode of 100 moves success by 0.01.
OFFSET_CAP_CM = 99.0


class SweepError(BadInputError):
    """A sweep folder that cannot be read; one line naming the file."""


class Aggregate(NamedTuple):
    """Statistics of one quantity over seeds."""

    n: int
    mean: float
    std: float  # sample standard deviation (ddof 1); nan for one seed
    ci95: tuple[float, float]  # Student-t interval of the mean; nan for one seed
    iqm: float  # interquartile mean: the 25 % trimmed mean, as rliable's aggregate_iqm


def score(success: float, offset_cm: float) -> float:
    """Tune's metric: success rate first, touchdown offset [cm] breaking ties (higher is better)."""
    off = offset_cm if math.isfinite(offset_cm) else OFFSET_CAP_CM
    return success - min(off, OFFSET_CAP_CM) / 1e4


def aggregate(values: np.ndarray) -> Aggregate:
    """Mean, std, 95 % CI of the mean and IQM of ``values`` (n,), NaNs dropped.

    scipy's Student-t interval and 25 % trimmed mean (the IQM) rather than rliable, whose
    stratified bootstrap is meant for many tasks and runs; a sweep has a few seeds of one task.
    """
    x = np.asarray(values, float)
    x = x[np.isfinite(x)]
    n = len(x)
    if n == 0:
        return Aggregate(0, math.nan, math.nan, (math.nan, math.nan), math.nan)
    mean = float(x.mean())
    if n == 1:
        return Aggregate(1, mean, math.nan, (math.nan, math.nan), mean)
    std = float(x.std(ddof=1))
    import scipy.stats  # here: about 0.9 s to import, which a refused sweep profile should not pay

    half = float(scipy.stats.t.ppf(0.975, n - 1) * std / math.sqrt(n))
    return Aggregate(n, mean, std, (mean - half, mean + half), float(scipy.stats.trim_mean(x, 0.25)))


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _json_file(path: Path) -> object:
    """The JSON in ``path``; :class:`SweepError` naming it when it cannot be read or parsed."""
    try:
        return jsonfile.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise SweepError(f"{path}: not valid JSON ({str(exc).splitlines()[0][:80]})") from None


def _train_record(path: Path) -> dict | None:
    """A finished trial's ``train.json`` (steps and wall time), None before it finished."""
    if not path.is_file():
        return None
    record = _json_file(path)
    if not isinstance(record, dict) or not _is_int(record.get("steps")) or \
            isinstance(record.get("wall_s"), bool) or not isinstance(record.get("wall_s"), int | float):
        raise SweepError(f"{path}: not a training record (needs an integer steps and a number wall_s)")
    return record


def read_trial_record(folder: Path) -> dict | None:
    """A trial folder's ``trial.json`` (id, seed, params), None before the trial wrote it.

    Raises:
        SweepError: the file is not valid JSON or not a trial record, or its id is not the folder's name.
    """
    info_path = folder / "trial.json"
    if not info_path.is_file():
        return None
    info = _json_file(info_path)
    if not isinstance(info, dict) or not isinstance(info.get("trial_id"), str) or \
            not _is_int(info.get("seed")) or not isinstance(info.get("params"), dict):
        raise SweepError(f"{info_path}: not a trial record (needs trial_id, an integer seed and params)")
    if info["trial_id"] != folder.name:  # an id is a name: it never points at another folder
        raise SweepError(f"{info_path}: trial_id {info['trial_id']!r} is not its folder's name {folder.name!r}")
    return info


def _trial_row(folder: Path) -> dict | None:
    info = read_trial_record(folder)
    if info is None:
        return None
    row = {"trial": info["trial_id"], "seed": info["seed"], **{f"param:{k}": v for k, v in info["params"].items()}}
    run = folder / "train"
    evals = run / "evals.csv"
    try:
        df = pd.read_csv(evals) if evals.is_file() and evals.stat().st_size else None
        if df is not None and not {"steps", "wall_s", "mean"} <= set(df.columns):
            raise ValueError("no steps, wall_s and mean columns")
        df = None if df is None else df.astype({"steps": int, "wall_s": float, "mean": float})
    except (ValueError, TypeError, UnicodeDecodeError, pd.errors.ParserError) as exc:
        raise SweepError(f"{evals}: not an evaluation log ({str(exc).splitlines()[0][:80]})") from None
    last = df.iloc[-1] if df is not None and len(df) else None
    train = _train_record(run / "train.json")
    steps = int(train["steps"]) if train else int(last["steps"]) if last is not None else 0
    wall = float(train["wall_s"]) if train else float(last["wall_s"]) if last is not None else math.nan
    success = float(last["mean"]) if last is not None else math.nan
    offset = float(last["offset_cm"]) if last is not None and "offset_cm" in last else math.nan
    row.update({
        "status": "finished" if train else "stopped" if last is not None else "no evaluation",
        "steps": steps,
        "final_success": success,
        "final_offset_cm": offset,
        "best_success": float(df["mean"].max()) if df is not None and len(df) else math.nan,
        "score": score(success, offset) if last is not None else math.nan,
        "wall_s": wall,
        "steps_per_s": steps / wall if wall and math.isfinite(wall) else math.nan,
        "resumed_from_steps": info.get("resumed_from_steps", 0),
    })  # fmt: skip
    return row


def trials_table(sweep_dir: Path) -> pd.DataFrame:
    """One row per trial folder under ``sweep_dir/trials`` (sorted by trial id)."""
    folders = sorted(p for p in (Path(sweep_dir) / "trials").glob("*") if p.is_dir())
    rows = [r for r in (_trial_row(f) for f in folders) if r is not None]
    if not rows:
        raise SweepError(f"{sweep_dir}: no trials (expected {Path(sweep_dir) / 'trials' / '<id>' / 'trial.json'})")
    return pd.DataFrame(rows)


def param_columns(table: pd.DataFrame) -> list[str]:
    return [c for c in table.columns if c.startswith("param:")]


def seed_table(table: pd.DataFrame) -> pd.DataFrame:
    """Per parameter set (all seeds alike otherwise): final success and offset over seeds."""
    params = param_columns(table)
    groups = table.groupby(params, dropna=False, sort=True) if params else [((), table)]
    rows = []
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        row = dict(zip(params, key, strict=True))
        row["seeds"] = " ".join(str(s) for s in sorted(g["seed"]))
        for col, name in (("final_success", "success"), ("final_offset_cm", "offset_cm")):
            a = aggregate(g[col].to_numpy())
            if name == "success":  # a rate: its interval cannot leave [0, 1]
                a = a._replace(ci95=tuple(float(np.clip(v, 0.0, 1.0)) for v in a.ci95))
            row.update({f"{name}_mean": a.mean, f"{name}_std": a.std, f"{name}_ci95_lo": a.ci95[0],
                        f"{name}_ci95_hi": a.ci95[1], f"{name}_iqm": a.iqm})  # fmt: skip
        row["n"] = len(g)
        rows.append(row)
    return pd.DataFrame(rows)


def to_markdown(df: pd.DataFrame) -> str:
    """A pipe table; floats with 4 significant digits, NaN as '-'."""
    def cell(v) -> str:
        if isinstance(v, float):
            return "-" if not math.isfinite(v) else f"{v:.4g}"
        return str(v)

    cols = [c.removeprefix("param:") for c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join(lines) + "\n"


def best_trial(table: pd.DataFrame) -> pd.Series | None:
    """The trial with the highest final score (success, then offset); None if none evaluated."""
    scored = table[np.isfinite(table["score"].astype(float))]
    return None if scored.empty else scored.sort_values(["score", "trial"], ascending=[False, True]).iloc[0]


def write_results(sweep_dir: Path, wall_s: float | None = None) -> dict:
    """Write trials, seed aggregate, best actor and sweep.json into ``sweep_dir``; return sweep.json's dict."""
    sweep_dir = Path(sweep_dir)
    table = trials_table(sweep_dir)
    seeds = seed_table(table)
    table.to_csv(sweep_dir / "trials.csv", index=False)
    (sweep_dir / "trials.md").write_text("## Trials\n\n" + to_markdown(table))
    seeds.to_csv(sweep_dir / "seeds.csv", index=False)
    (sweep_dir / "seeds.md").write_text("## Over seeds (mean, std, 95 % CI of the mean, IQM)\n\n" + to_markdown(seeds))
    best = best_trial(table)
    finished = int((table["status"] == "finished").sum())
    summary = {"folder": str(sweep_dir), "trials": len(table), "finished": finished, "wall_s": wall_s}
    if best is not None:
        src = sweep_dir / "trials" / str(best["trial"]) / "train"
        actor = src / "best.safetensors" if (src / "best.safetensors").is_file() else src / "final.safetensors"
        if actor.is_file():
            shutil.copyfile(actor, sweep_dir / "best.safetensors")
        summary["best"] = {"trial": str(best["trial"]), "seed": int(best["seed"]), "score": float(best["score"]),
                           "final_success": float(best["final_success"]), "actor": str(actor),
                           "params": {c.removeprefix("param:"): best[c] for c in param_columns(table)}}  # fmt: skip
    (sweep_dir / "sweep.json").write_text(json.dumps(summary, indent=2, default=_jsonable))
    return summary


def _jsonable(v):
    return v.item() if isinstance(v, np.generic) else str(v)


def learning_curves(sweep_dir: Path) -> dict[str, pd.DataFrame]:
    """Per parameter set: eval success (``mean`` of evals.csv) against steps, one column per seed."""
    table = trials_table(sweep_dir)
    params = param_columns(table)
    out: dict[str, pd.DataFrame] = {}
    for _, row in table.iterrows():
        label = ", ".join(f"{c.removeprefix('param:').split('.')[-1]}={row[c]}" for c in params) or "base profile"
        evals = Path(sweep_dir) / "trials" / str(row["trial"]) / "train" / "evals.csv"
        if not evals.is_file() or not evals.stat().st_size:
            continue
        df = pd.read_csv(evals)[["steps", "mean"]].set_index("steps")["mean"].rename(f"seed {row['seed']}")
        out[label] = pd.concat([out[label], df], axis=1) if label in out else df.to_frame()
    return out
