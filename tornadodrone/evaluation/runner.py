"""Run all episodes of a scenario for one controller in one batched world; write a run folder.

The folder's format (profile.yaml, episodes.csv, traces.npz, summary.json) is owned by
:mod:`tornadodrone.runfolder`. Evaluation knows controllers only through :class:`Controller`.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NamedTuple, Protocol

import numpy as np
import pandas as pd

from tornadodrone import runfolder
from tornadodrone.env import rng
from tornadodrone.env.observation import Measurement, measure
from tornadodrone.env.world import Crash, Status, World
from tornadodrone.errors import BadInputError
from tornadodrone.evaluation import metrics
from tornadodrone.profiles import Profile


class Controller(Protocol):
    """Anything that turns measurements into PID target positions, in batch."""

    name: str

    def reset(self, mask: np.ndarray, m: Measurement) -> None:
        """Start the episodes of the drones in ``mask`` (n,) bool, measured as ``m``."""

    def targets(self, m: Measurement, active: np.ndarray | None = None) -> np.ndarray:
        """PID targets (n, 3) [m, world]; ``active`` (n,) bool marks the drones still flying."""

    def describe(self) -> dict:
        """What the controller flies with, as JSON-able data (the run folder records it)."""


class ScenarioResult(NamedTuple):
    name: str
    summary: dict
    episodes: pd.DataFrame
    folder: Path | None
    wall_s: float


def episode_seeds(seed: int, n: int) -> np.ndarray:
    """Seeds of episodes 0..n-1 of a scenario run with ``seed``: (n,) uint64."""
    ids = np.arange(n, dtype=np.uint64)
    lo = rng.uniform(np.full(n, seed, dtype=np.uint64), ids, 900)
    return (lo * 2**63).astype(np.uint64)


TRACE_BYTES_PER_STEP = 4 * 3 * 6 + 1  # float32 (x, y, z) of the six vector traces, and the active flag


def machine_memory_bytes() -> int | None:
    """Physical memory of this machine, None where the OS does not say."""
    try:
        return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):
        return None


def _check_trace_memory(name: str, episodes: int, steps: int) -> None:
    """Refuse a run whose traces would not fit in half the machine's memory, before anything is allocated.

    The trace arrays are allocated lazily, so an oversized run would not fail at once: it would
    fill memory step by step until the kernel killed it, with no message and no run folder.
    """
    need, have = episodes * steps * TRACE_BYTES_PER_STEP, machine_memory_bytes()
    if have is not None and need > have / 2:
        raise BadInputError(f"{name}: {episodes} episodes of {steps} policy steps keep {need / 2**30:.1f} GiB of "
                            f"traces, more than half of this machine's {have / 2**30:.1f} GiB; give fewer "
                            "--episodes or a shorter env.episode_s")  # fmt: skip


def run_scenario(
    profile: Profile,
    make_controller: Callable[[int, float], Controller],
    episodes: int | None = None,
    seed: int | Sequence[int] | None = None,
    out_dir: Path | None = None,
    on_step: Callable[[int, int], None] | None = None,
    make_world: Callable[..., World] = World,
) -> ScenarioResult:
    """Run ``episodes`` episodes of ``profile``'s scenario; write the run folder if ``out_dir``.

    Args:
        episodes: episodes per evaluation seed.
        seed: the evaluation seed, or several: each draws ``episodes`` episodes, pooled in one
            batch and one table (``tornado eval --seeds N``), so a comparison rests on more than
            one seed's draws. The summary records what ran.
        make_controller: ``(n, dt_s) -> Controller`` for a batch of n drones at the policy rate.
        on_step: called with (step, max_steps) after every policy step (progress bars).
        make_world: ``(cfg, n=...) -> World``; pass ``BulletWorld`` to fly the episodes in PyBullet.
    """
    t0 = time.perf_counter()
    cfg = profile.env
    per_seed = episodes or profile.evaluation.episodes
    seed = profile.evaluation.seed if seed is None else seed
    eval_seeds = [int(seed)] if isinstance(seed, int | np.integer) else [int(s) for s in seed]
    n = per_seed * len(eval_seeds)
    _check_trace_memory(profile.name, n, cfg.max_policy_steps)
    world = make_world(cfg, n=n)
    seeds = np.concatenate([episode_seeds(s, per_seed) for s in eval_seeds])
    world.reset(seeds=seeds)
    dt = 1.0 / cfg.policy_hz
    ctrl = make_controller(n, dt)
    m = measure(world, cfg.realism)
    ctrl.reset(np.ones(n, bool), m)
    T = cfg.max_policy_steps
    every = profile.evaluation.trace_every
    rec = {f: np.zeros((T, n, 3), np.float32) for f in runfolder.VECTOR_TRACES}
    active_log = np.zeros((T, n), bool)
    final_step = np.full(n, T)
    steps = 0
    for t in range(T):
        active = ~world.done
        if not active.any():
            break
        target = ctrl.targets(m, active)
        world.step(target)
        rec["target"][t] = target
        rec["drone_pos"][t] = world.pos
        rec["drone_vel"][t] = world.vel
        rec["pad_pos"][t] = world.pad.pos
        rec["pad_vel"][t] = world.pad.vel
        rec["wind_force"][t] = world.wind_force
        active_log[t] = active
        final_step[active & world.done] = t + 1
        m = measure(world, cfg.realism)
        steps = t + 1
        if on_step:
            on_step(t + 1, T)
    rec = {k: v[:steps] for k, v in rec.items()}
    active_log = active_log[:steps]

    rows, pooled = [], {"actual": [], "target": [], "windy": []}
    snap_w = max(1, int(round(metrics.SNAP_WINDOW_S * cfg.policy_hz)))
    for i in range(n):
        a = active_log[:, i]
        dv, pv = rec["drone_vel"][a, i], rec["pad_vel"][a, i]
        windy = np.linalg.norm(rec["wind_force"][a, i], axis=1) > metrics.WIND_THRESHOLD_N
        pooled["actual"].append(rec["drone_pos"][a, i])
        pooled["target"].append(rec["target"][a, i])
        pooled["windy"].append(windy)
        status = int(world.status[i])
        outcome = {Status.SUCCESS: "success", Status.CRASHED: "crash"}.get(status, "timeout")
        touched = world.td_time[i] > 0
        rows.append({
            "episode": i,
            "seed": int(seeds[i]),
            "outcome": outcome,
            "crash": Crash(int(world.crash_code[i])).name.lower() if outcome == "crash" else "",
            "touchdown_offset_cm": 100 * world.td_offset[i] if touched else np.nan,
            "rest_offset_cm": 100 * world.rest_offset[i] if status == Status.SUCCESS else np.nan,
            "touchdown_speed_mps": float(np.linalg.norm(world.td_rel_vel[i])) if touched else np.nan,
            "touchdown_vz_mps": float(world.td_rel_vel[i, 2]) if touched else np.nan,
            "touchdown_tilt_deg": float(np.degrees(world.td_tilt[i])) if touched else np.nan,
            "time_to_land_s": float(world.td_time[i]) if touched else np.nan,
            "velocity_correlation": metrics.velocity_correlation(dv, pv),
            "velocity_snap_mps": metrics.velocity_snap(dv, snap_w),
            "wind_fraction": float(windy.mean()) if len(windy) else 0.0,
        })  # fmt: skip
    table = pd.DataFrame(rows, columns=list(runfolder.EPISODE_COLUMNS))
    wind_rec = metrics.wind_recognition(
        np.concatenate(pooled["actual"]), np.concatenate(pooled["target"]), np.concatenate(pooled["windy"])
    )
    summary = metrics.summarize(table, wind_rec)
    summary.update({"scenario": profile.name, "controller": ctrl.name, "controller_config": ctrl.describe(),
                    "realism": cfg.realism.name, "seed": eval_seeds[0] if len(eval_seeds) == 1 else eval_seeds,
                    "policy_steps": steps})  # fmt: skip
    if hasattr(world, "close"):
        world.close()
    wall = time.perf_counter() - t0
    folder = None
    if out_dir is not None:
        traces = {k: v[::every] for k, v in rec.items()}
        traces.update(active=active_log[::every], t_s=np.arange(steps)[::every] * dt)
        folder = runfolder.write_scenario(Path(out_dir), profile, table, traces, summary)
    return ScenarioResult(profile.name, summary, table, folder, wall)
