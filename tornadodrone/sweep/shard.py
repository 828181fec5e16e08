"""Evaluation at scale: shard a suite's episodes over Ray workers, merge into one run folder.

Episode ``k`` of a scenario run with seed ``s`` is a pure function of ``episode_seeds(s, n)[k]``,
and that seed depends on ``(s, k)`` only (counter-based draws, see
:mod:`tornadodrone.env.rng`). A shard therefore runs episodes ``k0..k1-1`` in a world of
``k1 - k0`` drones reset with exactly those seeds, and the merged ``episodes.csv`` and
``summary.json`` are byte-identical to a single-process run. ``traces.npz`` matches on every
step an episode is active; after an episode ends (and a shard stops stepping) its columns hold
the last recorded state, where a single process would have kept recording the finished drone.
"""

from __future__ import annotations

import copy
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd

from tornadodrone import runfolder
from tornadodrone.env.world import World
from tornadodrone.evaluation import metrics
from tornadodrone.evaluation.runner import ScenarioResult, episode_seeds, run_scenario
from tornadodrone.evaluation.suite import ControllerFactory, run_meta, scenario_dirname
from tornadodrone.profiles import Profile

TRACE_FIELDS = runfolder.VECTOR_TRACES


class Shard(NamedTuple):
    """Episodes ``start..stop-1`` of scenario ``index`` of a suite."""

    index: int
    start: int
    stop: int


class ShardResult(NamedTuple):
    shard: Shard
    episodes: pd.DataFrame  # rows of EPISODE_COLUMNS, episode and seed already global
    summary: dict  # run_scenario's summary of the shard alone (controller name, policy_steps)
    traces: dict[str, np.ndarray]  # every policy step: TRACE_FIELDS (T_shard, k, 3) float32, active (T_shard, k)


def plan_shards(episodes: list[int], workers: int) -> list[Shard]:
    """Split each scenario's episodes into about ``workers`` contiguous shards.

    Args:
        episodes: episodes per scenario.
        workers: Ray workers; each scenario is cut into ``min(workers, n)`` near-equal shards, so
            one scenario alone still uses every worker.
    """
    shards = []
    for index, n in enumerate(episodes):
        cuts = np.linspace(0, n, min(workers, n) + 1).round().astype(int)
        shards += [Shard(index, int(a), int(b)) for a, b in zip(cuts[:-1], cuts[1:], strict=True) if b > a]
    return shards


def _seeded_world(make_world: Callable[..., World], seeds: np.ndarray) -> Callable[..., World]:
    """A world factory whose first full reset uses ``seeds`` (the shard's global episode seeds).

    run_scenario resets with ``episode_seeds(seed, k)``, the seeds of episodes 0..k-1; a shard
    needs those of ``start..stop-1``. Only the reset is redirected, so the episode loop and the
    metrics stay run_scenario's own.
    """

    def factory(cfg, n: int) -> World:
        world = make_world(cfg, n=n)
        reset = world.reset

        def shard_reset(mask=None, seeds=None, _shard_seeds=seeds):
            return reset(mask, _shard_seeds if mask is None else seeds)

        world.reset = shard_reset
        return world

    return factory


class _PlacedActor:
    """The actor evaluated in a batch of the whole scenario's size, with the shard's rows in place.

    BLAS picks its kernels and blocking by a matrix's row count, so one observation's float32
    action can differ in the last bit between a batch of 13 and one of 5 (seen with numpy's
    OpenBLAS). Evaluating each shard's rows at their global places in a batch of ``n_total``
    rows repeats the single-process arithmetic exactly; the other rows are zeros and ignored.
    """

    def __init__(self, actor, n_total: int, start: int) -> None:
        self.actor, self.n_total, self.start = actor, n_total, start

    def act(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        batch = np.zeros((self.n_total, obs.shape[-1]), np.float32)
        batch[self.start : self.start + len(obs)] = obs
        return self.actor.act(batch)[self.start : self.start + len(obs)]


def _placed_controller(make_controller, n_total: int, start: int):
    """``make_controller`` whose network (a controller's ``actor``, if any) sees the shard's rows in place.

    The controller is copied, not changed: the eval command hands every scenario one Agent.
    """

    def make(n: int, dt_s: float):
        ctrl = make_controller(n, dt_s)
        if hasattr(getattr(ctrl, "actor", None), "act"):
            ctrl = copy.copy(ctrl)
            ctrl.actor = _PlacedActor(ctrl.actor, n_total, start)
        return ctrl

    return make


def run_shard(profile: Profile, make_controller, shard: Shard, episodes: int, seed: int,
              make_world: Callable[..., World] | None = None) -> ShardResult:  # fmt: skip
    """Run one shard in this process (a Ray task calls this): episodes, shard summary, full traces."""
    seeds = episode_seeds(seed, episodes)[shard.start : shard.stop]
    # Full-rate traces, so that the merge can pool the wind-recognition samples exactly.
    full = profile.model_copy(update={"evaluation": profile.evaluation.model_copy(update={"trace_every": 1})})
    with tempfile.TemporaryDirectory(prefix="tornado-shard-") as tmp:
        make = _placed_controller(make_controller, episodes, shard.start)
        r = run_scenario(full, make, shard.stop - shard.start, seed, Path(tmp), None,
                         _seeded_world(make_world or World, seeds))  # fmt: skip
        with np.load(Path(tmp) / "traces.npz", allow_pickle=False) as data:
            traces = {k: data[k] for k in (*TRACE_FIELDS, "active")}
    table = r.episodes.copy()
    table["episode"] = np.arange(shard.start, shard.stop)
    table["seed"] = [int(s) for s in seeds]
    return ShardResult(shard, table, r.summary, traces)


def _pad_steps(a: np.ndarray, steps: int, fill_last: bool) -> np.ndarray:
    """Extend (T, ...) to (steps, ...): repeat the last row, or zeros (False) for ``active``."""
    if len(a) == steps:
        return a
    if fill_last and len(a):
        tail = np.repeat(a[-1:], steps - len(a), axis=0)
    else:
        tail = np.zeros((steps - len(a), *a.shape[1:]), a.dtype)
    return np.concatenate([a, tail])


def merge_shards(profile: Profile, parts: list[ShardResult], seed: int, folder: Path | None,
                 wall_s: float) -> ScenarioResult:  # fmt: skip
    """Merge one scenario's shards (any order) into run_scenario's result and run folder."""
    parts = sorted(parts, key=lambda p: p.shard.start)
    table = pd.concat([p.episodes for p in parts], ignore_index=True)
    steps = max(p.summary["policy_steps"] for p in parts)
    pooled = {"actual": [], "target": [], "windy": []}
    for p in parts:  # in episode order, as run_scenario pools them
        tr = p.traces
        for i in range(tr["active"].shape[1]):
            a = tr["active"][:, i]
            pooled["actual"].append(tr["drone_pos"][a, i])
            pooled["target"].append(tr["target"][a, i])
            pooled["windy"].append(np.linalg.norm(tr["wind_force"][a, i], axis=1) > metrics.WIND_THRESHOLD_N)
    wind_rec = metrics.wind_recognition(*(np.concatenate(pooled[k]) for k in ("actual", "target", "windy")))
    summary = metrics.summarize(table, wind_rec)
    first = parts[0].summary
    summary.update({"scenario": profile.name, "controller": first["controller"],
                    "controller_config": first["controller_config"], "realism": first["realism"], "seed": seed,
                    "policy_steps": steps})  # fmt: skip
    if folder is not None:
        every = profile.evaluation.trace_every
        traces = {f: np.concatenate([_pad_steps(p.traces[f], steps, True) for p in parts], axis=1)[::every]
                  for f in TRACE_FIELDS}  # fmt: skip
        active = np.concatenate([_pad_steps(p.traces["active"], steps, False) for p in parts], axis=1)
        traces.update(active=active[::every], t_s=np.arange(steps)[::every] * (1.0 / profile.env.policy_hz))
        folder = runfolder.write_scenario(folder, profile, table, traces, summary)
    return ScenarioResult(profile.name, summary, table, folder, wall_s)


def run_suite_sharded(
    profiles: list[Profile],
    controller_for: ControllerFactory,
    kind: str,
    out_dir: Path,
    workers: int,
    episodes: int | None = None,
    seed: int | None = None,
    on_shard: Callable[[int, int], None] | None = None,
    extra: dict | None = None,
    make_world: Callable | None = None,
    address: str | None = None,
) -> list[ScenarioResult]:
    """:func:`~tornadodrone.evaluation.suite.run_suite` with episodes sharded over ``workers`` Ray workers.

    Writes the same run folder as ``run_suite``; ``run.json`` adds ``workers``.

    Args:
        workers: shards per scenario, and the CPUs of a local Ray (one per task).
        on_shard: called with (shards done, shards total) as shards finish.
        address: Ray cluster address (see :func:`tornadodrone.sweep.cluster.connect`).
    """
    from tornadodrone.sweep.cluster import connect

    ray = connect(address, num_cpus=workers, needed_by=f"--workers {workers}")
    t0 = time.perf_counter()
    counts = [episodes or p.evaluation.episodes for p in profiles]
    seeds = [p.evaluation.seed if seed is None else seed for p in profiles]
    task = ray.remote(num_cpus=1)(run_shard)
    shards = plan_shards(counts, workers)
    pending = {task.remote(profiles[s.index], controller_for(profiles[s.index]), s, counts[s.index],
                           seeds[s.index], make_world): s for s in shards}  # fmt: skip
    done: dict[int, list[ShardResult]] = {i: [] for i in range(len(profiles))}
    finished_s: dict[int, float] = {}
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        shard = pending.pop(ready[0])
        done[shard.index].append(ray.get(ready[0]))
        finished_s[shard.index] = time.perf_counter() - t0
        if on_shard:
            on_shard(len(shards) - len(pending), len(shards))
    out_dir.mkdir(parents=True, exist_ok=True)
    results = [merge_shards(p, done[i], seeds[i], out_dir / scenario_dirname(p.name), finished_s[i])
               for i, p in enumerate(profiles)]  # fmt: skip
    meta = run_meta(kind, results, time.perf_counter() - t0, {"workers": workers, **(extra or {})})
    runfolder.write_run(out_dir, meta)
    return results
