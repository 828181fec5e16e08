"""The paper's figures as PNG files (matplotlib, no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tornadodrone.env import wind  # noqa: E402
from tornadodrone.env.reward import landing_reward  # noqa: E402
from tornadodrone.env.world import World  # noqa: E402
from tornadodrone.errors import writing  # noqa: E402
from tornadodrone.evaluation import metrics  # noqa: E402
from tornadodrone.profiles import EnvConfig, load_profile  # noqa: E402
from tornadodrone.report.runs import EvalRun, ScenarioRun, TrainRun  # noqa: E402

DRONE, PAD, IMPELLER = "tab:blue", "tab:red", "tab:green"


def save_figure(fig: plt.Figure, path: Path) -> Path:
    """Lay out, write ``path`` (PNG, 90 dpi) and close ``fig``; return ``path``."""
    fig.tight_layout()
    try:
        with writing(path):
            fig.savefig(path, dpi=90)
    finally:
        plt.close(fig)
    return path


def representative_episode(sc: ScenarioRun) -> int:
    """The episode the figures show: the first successful one if any, else episode 0."""
    ok = np.flatnonzero(sc.episodes["outcome"].to_numpy() == "success")
    return int(ok[0]) if len(ok) else 0


def _titled(sc: ScenarioRun, run_label: str) -> str:
    """``run, SCENARIO`` for a figure title (just the scenario without a run label)."""
    return f"{run_label}, {sc.name}" if run_label else sc.name


def trajectory_figure(sc: ScenarioRun, path: Path, run_label: str = "") -> Path:
    """3-D and top-down trajectory of one episode: drone blue, pad red, impeller green, touchdown x.

    ``run_label`` (the run's :attr:`EvalRun.label`) names the run in the title and the drone's legend entry.
    """
    tr = sc.traces()
    i = representative_episode(sc)
    a = tr["active"][:, i]
    drone, pad = tr["drone_pos"][a, i], tr["pad_pos"][a, i]
    prof = load_profile(sc.folder / "profile.yaml")
    imp = prof.env.wind.impeller
    fig = plt.figure(figsize=(11, 5))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    drone_name = f"drone ({run_label})" if run_label else "drone"
    ax3.plot(*drone.T, color=DRONE, label=drone_name)
    ax3.plot(*pad.T, color=PAD, label="pad top centre")
    ax2.plot(drone[:, 0], drone[:, 1], color=DRONE, label=drone_name)
    ax2.plot(pad[:, 0], pad[:, 1], color=PAD, label="pad top centre")
    if imp.rpm > 0 or imp.rpm_range:
        origin, _ = wind.impeller_geometry(imp)
        nozzle = pad + origin  # pad frame ~ world frame up to the pad's small tilt
        ax3.plot(*nozzle.T, color=IMPELLER, label="impeller")
        ax2.plot(nozzle[:, 0], nozzle[:, 1], color=IMPELLER, label="impeller")
    row = sc.episodes.iloc[i]
    if row["outcome"] == "success" or not np.isnan(row["touchdown_offset_cm"]):
        ax3.scatter(*drone[-1], color="k", marker="x", s=60, label="touchdown")
        ax2.scatter(drone[-1, 0], drone[-1, 1], color="k", marker="x", s=60, label="touchdown")
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    ax2.set_xlabel("x [m]")
    ax2.set_ylabel("y [m]")
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.legend(loc="best", fontsize=8)
    fig.suptitle(f"{_titled(sc, run_label)}, episode {i} ({row['outcome']})")
    return save_figure(fig, path)


def velocity_figure(sc: ScenarioRun, path: Path, run_label: str = "") -> Path:
    """Drone and pad velocity [m/s] per axis over time [s] for one episode; ``run_label`` names the run."""
    tr = sc.traces()
    i = representative_episode(sc)
    a = tr["active"][:, i]
    t = tr["t_s"][a]
    fig, axes = plt.subplots(3, 1, figsize=(8, 6), sharex=True)
    for k, ax in enumerate(axes):
        ax.plot(t, tr["drone_vel"][a, i, k], color=DRONE, label=f"drone ({run_label})" if run_label else "drone")
        ax.plot(t, tr["pad_vel"][a, i, k], color=PAD, label="pad")
        ax.set_ylabel(f"v{'xyz'[k]} [m/s]")
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"{_titled(sc, run_label)}, velocities, episode {i} ({sc.episodes.iloc[i]['outcome']})")
    return save_figure(fig, path)


def wind_recognition_figure(run: EvalRun, path: Path) -> Path:
    """Bars of actual-vs-predicted position Pearson per axis, wind vs no-wind, per scenario."""
    names, wind_r, calm_r = [], [], []
    for name, sc in run.scenarios.items():
        tr = sc.traces()
        act = tr["active"]
        windy = np.linalg.norm(tr["wind_force"], axis=2) > metrics.WIND_THRESHOLD_N
        rec = metrics.wind_recognition(tr["drone_pos"][act], tr["target"][act], windy[act])
        names.append(name)
        wind_r.append([rec[f"{ax}_wind"] for ax in "xyz"])
        calm_r.append([rec[f"{ax}_no_wind"] for ax in "xyz"])
    wind_r, calm_r = np.nan_to_num(np.array(wind_r)), np.nan_to_num(np.array(calm_r))
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(max(6, 1.3 * len(names)), 4))
    for k, axis in enumerate("xyz"):
        ax.bar(x + (k - 1) * 0.27 - 0.06, calm_r[:, k], 0.12, label=f"{axis} no wind", color=f"C{k}", alpha=0.5)
        ax.bar(x + (k - 1) * 0.27 + 0.06, wind_r[:, k], 0.12, label=f"{axis} wind", color=f"C{k}")
    ax.set_xticks(x, names, rotation=30, ha="right")
    ax.set_ylabel("Pearson(actual, predicted)")
    ax.set_ylim(-0.2, 1.05)
    ax.legend(ncol=3, fontsize=7)
    ax.set_title(f"Wind recognition: {run.label}")
    return save_figure(fig, path)


def offsets_figure(runs: list[EvalRun], path: Path) -> Path:
    """Every run's touchdown offsets [cm] over its landings, overlaid, one panel per scenario (empirical CDFs).

    A curve to the left lands closer; the legend names each run with its mean.
    """
    names = list(dict.fromkeys(n for r in runs for n in r.scenarios))
    cols = min(5, len(names))
    rows = -(-len(names) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.8 * rows), squeeze=False, sharex=True)
    for ax, name in zip(axes.flat, names, strict=False):
        for run in runs:
            if name not in run.scenarios:
                continue
            ep = run.scenarios[name].episodes
            off = np.sort(ep.loc[ep["outcome"] == "success", "touchdown_offset_cm"].dropna().to_numpy(float))
            if len(off):
                ax.step(off, np.arange(1, len(off) + 1) / len(off), where="post",
                        label=f"{run.label} ({off.mean():.2f} cm)")  # fmt: skip
        ax.set_title(name, fontsize=10)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:  # no landings in any run: no curve to name
            ax.legend(fontsize=6, loc="lower right")
    for ax in axes.flat[len(names):]:
        ax.set_visible(False)
    for k, ax in enumerate(axes.flat[: len(names)]):
        if k + cols >= len(names):  # the lowest panel of its column carries the axis label
            ax.xaxis.set_tick_params(labelbottom=True)
            ax.set_xlabel("touchdown offset [cm]")
    for ax in axes[:, 0]:
        ax.set_ylabel("share of landings")
    fig.suptitle("Touchdown offsets of every run (empirical CDF over the landings)")
    fig.tight_layout()
    return save_figure(fig, path)


def training_figure(run: TrainRun, path: Path, name: str = "") -> Path:
    """Mean training-episode reward and length vs steps (paper Figs. 5-6); titled ``name`` (default the folder's)."""
    p = run.progress.dropna(subset=["mean_reward"])
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    if p.empty:  # no training episode ended yet: say so rather than draw empty axes
        last = int(run.progress["steps"].max()) if len(run.progress) else 0
        note = f"no training episode finished within {last:,} steps: no reward or length to plot"
        for ax in (ax1, ax2):
            ax.text(0.5, 0.5, note, ha="center", va="center", transform=ax.transAxes, fontsize=10, color="0.3")
            ax.set_yticks([])
            ax.set_xlim(0, max(last, 1))
    ax1.plot(p["steps"], p["mean_reward"], color="C0")
    ax1.set_ylabel("mean episode reward")
    ax2.plot(p["steps"], p["mean_length"], color="C1")
    ax2.set_ylabel("mean episode length [steps]")
    ax2.set_xlabel("environment steps")
    if run.evals is not None and len(run.evals):
        ax3 = ax1.twinx()
        ax3.plot(run.evals["steps"], run.evals["mean"], "k--o", ms=3, label="eval success")
        ax3.set_ylabel("eval success")
        ax3.set_ylim(0, 1)
    fig.suptitle(f"Training: {name or run.folder.name}")
    return save_figure(fig, path)


def reward_figure(cfg: EnvConfig, path: Path) -> Path:
    """The step reward over the x-z plane through the pad centre (drone still, no progress)."""
    xs, zs = np.linspace(-2.0, 2.0, 161), np.linspace(0.05, 2.5, 99)
    X, Z = np.meshgrid(xs, zs)
    n = X.size
    world = World(cfg, n=n)
    world.reset()
    world.pad.pos[:] = [0.0, 0.0, cfg.pad.top_height_m]
    world.pad.vel[:] = 0.0
    world.pos[:] = np.column_stack([X.ravel(), np.zeros(n), Z.ravel()])
    world.vel[:] = 0.0
    d = np.linalg.norm(world.pad.pos - world.pos, axis=1)
    r = landing_reward(world, d, cfg.reward).reshape(X.shape)
    fig, ax = plt.subplots(figsize=(8, 5))
    mesh = ax.pcolormesh(X, Z, r, cmap="viridis", shading="auto")
    half = cfg.pad.size_m / 2
    ax.add_patch(plt.Rectangle((-half, cfg.pad.top_height_m - cfg.pad.size_m), 2 * half, cfg.pad.size_m,
                               fill=False, edgecolor="r", lw=1.5))  # fmt: skip
    fig.colorbar(mesh, label="step reward")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_title("Landing reward around the pad (y = 0, drone at rest)")
    return save_figure(fig, path)
