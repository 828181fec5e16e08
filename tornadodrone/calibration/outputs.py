"""What ``tornado calibrate`` writes: the comparison tables, an overlay figure, the fitted realism.

A calibration folder holds ``run.json`` (what ran: flights, realism, seed, repeats),
``comparison.csv`` / ``comparison.md`` (one row per figure, real against simulated),
``flights.csv`` (every figure of every real and simulated flight), ``overlay.png`` (real and
simulated trajectories of a few flights, and every landing's offsets), ``estimator.csv`` (our
estimator run on each flight's logged IMU and Vicon against its logged estimate) and, after a fit,
``realism.yaml`` (a realism profile: ``env.realism`` fields, loadable with ``base:`` or copied
into ``profiles/realism/``) and ``fit_history.csv`` (every setting the search tried).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from tornadodrone.calibration.fit import Comparison, FitResult
from tornadodrone.errors import writing

REALISM_HEADER = """\
# A realism fitted by `tornado calibrate --fit` to real Crazyflie flights; the command, its flights
# and seed are in the calibration folder's run.json. Measured: payload_kg (hover motor command),
# battery_* (logged voltage). Searched: mocap_latency_s, force_noise_n, thrust_tilt_deg, restitution.
# The rest come from the realism the fit started from.
"""


def _fmt(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"


def comparison_markdown(c: Comparison) -> str:
    """The comparison as a markdown table (medians over flights, paired)."""
    lines = [f"Realism `{c.realism.name}`: medians over the flights (simulated: each flight replayed "
             f"{len(c.sims) // max(1, c.flights['source'].eq('real').sum())} times).", "",
             "| figure | unit | real | sim | sim / real | real mean, 95 % CI | sim mean |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for _, r in c.table.iterrows():
        lo, hi = r["real mean 95% CI low"], r["real mean 95% CI high"]
        ci = f"{_fmt(lo)} - {_fmt(hi)}" if math.isfinite(lo) else "-"
        lines.append(f"| {r['figure']} | {r['unit']} | {_fmt(r['real'])} | {_fmt(r['sim'])} | "
                     f"{_fmt(r['sim/real'])} | {ci} | {_fmt(r['sim mean'])} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def write_realism(path: Path, result: FitResult) -> None:
    """The fitted realism as a profile of ``env.realism`` fields."""
    fields = result.realism.model_dump(mode="json")
    path.write_text(REALISM_HEADER + yaml.safe_dump(fields, sort_keys=False))


def overlay_figure(path: Path, c: Comparison, logs: dict[str, pd.DataFrame], max_flights: int = 3) -> None:
    """Real (solid) against simulated (dashed) x, y, z of the first flights, and every landing from above."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(logs)[:max_flights]
    repeats = len(c.sims) // max(1, len(logs))
    fig, axes = plt.subplots(len(names) + 1, 1, figsize=(9, 2.6 * (len(names) + 1)), squeeze=False)
    for ax, name in zip(axes[:-1, 0], names, strict=False):
        real = logs[name]
        sim = c.sims[list(logs).index(name) * repeats]
        t0 = sim["t"].iloc[0]
        real = real[real["t"] >= t0]
        for col, color in (("px", "C0"), ("py", "C1"), ("pz", "C2")):
            ax.plot(real["t"] - t0, real[col], color=color, lw=1.2, label=f"{col[1]} real")
            ax.plot(sim["t"] - t0, sim[col], color=color, lw=1.0, ls="--", label=f"{col[1]} sim")
        ax.set_title(f"{name}: real (solid) and simulated (dashed), realism {c.realism.name}", fontsize=9)
        ax.set_ylabel("m")
        ax.set_xlabel("time since take-off [s]", fontsize=8)
        ax.legend(fontsize=7, ncol=6, loc="upper right")
    ax = axes[-1, 0]
    f = c.flights
    order = list(logs)
    for source, marker, field in (("real", "o", "touchdown_offset_m"), ("sim", "x", "touchdown_offset_m"),
                                  ("real", "s", "rest_offset_m"), ("sim", "+", "rest_offset_m")):  # fmt: skip
        rows = f[f["source"] == source]
        x = np.array([order.index(n) for n in rows["flight"]], float)
        x += -0.2 if field == "touchdown_offset_m" else 0.2
        ax.scatter(x, 100 * rows[field], marker=marker, s=18, label=f"{field.split('_')[0]} offset, {source}")
    ax.set_xticks(range(len(order)), [n.replace("_rep", " ") for n in order], rotation=60, fontsize=6, ha="right")
    ax.set_ylabel("cm from the held setpoint")
    ax.set_title(f"landings: each flight real and replayed {repeats}x (realism {c.realism.name})", fontsize=9)
    ax.legend(fontsize=7, ncol=4)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# Every name write_outputs may write into the calibration folder (the folder's manifest lists them).
OUTPUT_ENTRIES = ("run.json", "comparison.csv", "comparison.md", "flights.csv", "overlay.png", "realism.yaml",
                  "fit_history.csv", "estimator.csv")  # fmt: skip


def write_outputs(out: Path, c: Comparison, logs: dict[str, pd.DataFrame], run: dict,
                  result: FitResult | None = None, estimator: pd.DataFrame | None = None) -> list[Path]:  # fmt: skip
    """Write the calibration folder ``out``; returns the files written.

    The fitted realism first (what a fit is run for), ``run.json`` last (a folder with it is whole); a
    write that fails (a full disk) raises an ``OSError`` naming its file.
    """
    writes: list[tuple[Path, Callable[[Path], object]]] = []
    if result is not None:
        writes += [(out / "realism.yaml", lambda p: write_realism(p, result)),
                   (out / "fit_history.csv", lambda p: result.history.to_csv(p, index=False))]  # fmt: skip
    writes += [(out / "comparison.csv", lambda p: c.table.to_csv(p, index=False)),
               (out / "comparison.md", lambda p: p.write_text(comparison_markdown(c))),
               (out / "flights.csv", lambda p: c.flights.to_csv(p, index=False))]  # fmt: skip
    if estimator is not None:
        writes.append((out / "estimator.csv", lambda p: estimator.to_csv(p, index=False)))
    writes += [(out / "overlay.png", lambda p: overlay_figure(p, c, logs)),
               (out / "run.json", lambda p: p.write_text(json.dumps(run, indent=2, default=str) + "\n"))]  # fmt: skip
    files = []
    for path, write in writes:
        with writing(path):
            write(path)
        files.append(path)
    return files
