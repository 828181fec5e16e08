"""Run a controller through several scenarios into one run folder (``RUN/<scenario>/...``)."""

from __future__ import annotations

import contextlib
import platform
import time
from collections.abc import Callable
from pathlib import Path

from tornadodrone import runfolder
from tornadodrone.errors import Interrupted
from tornadodrone.evaluation.runner import Controller, ScenarioResult, run_scenario
from tornadodrone.profiles import Profile

ControllerFactory = Callable[[Profile], Callable[[int, float], Controller]]
scenario_dirname = runfolder.scenario_dirname


def _one_or_each(per_scenario: dict) -> object:
    """The value every scenario shares, else ``{scenario: value}``."""
    values = list(per_scenario.values())
    return values[0] if values and all(v == values[0] for v in values) else per_scenario


def run_suite(
    profiles: list[Profile],
    controller_for: ControllerFactory,
    kind: str,
    out_dir: Path,
    episodes: int | None = None,
    seed: int | None = None,
    on_step: Callable[[str, int, int], None] | None = None,
    extra: dict | None = None,
    make_world: Callable | None = None,
) -> list[ScenarioResult]:
    """Evaluate every profile; write ``out_dir/run.json`` describing the run and one folder per scenario.

    ``seed`` None runs each scenario with its profile's ``evaluation.seed``; run.json records the
    seed used (one number when all scenarios share it, else ``{scenario: seed}``).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    results, cut = [], False
    try:
        for prof in profiles:
            step = (lambda t, T, name=prof.name: on_step(name, t, T)) if on_step else None
            kwargs = {"make_world": make_world} if make_world else {}
            folder = out_dir / scenario_dirname(prof.name)
            results.append(run_scenario(prof, controller_for(prof), episodes, seed, folder, step, **kwargs))
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM: what finished stays a run a report reads, and says it was cut
        if not results:
            raise Interrupted(f"interrupted before the first scenario finished; {out_dir} holds no run") from None
        cut, not_run = True, [p.name for p in profiles[len(results):]]
        extra = {**(extra or {}), "interrupted": {"scenarios_not_run": not_run}}
    except Exception as exc:  # a later scenario failed (a full disk, a bad world): the finished ones stay a run
        if results:
            not_run = [p.name for p in profiles[len(results):]]
            cut_extra = {**(extra or {}), "interrupted": {"scenarios_not_run": not_run, "error": str(exc)}}
            with contextlib.suppress(Exception):  # best effort: the disk that failed may refuse this too
                runfolder.write_run(out_dir, run_meta(kind, results, time.perf_counter() - t0, cut_extra))
        raise
    runfolder.write_run(out_dir, run_meta(kind, results, time.perf_counter() - t0, extra))
    if cut:
        raise Interrupted(f"interrupted: {out_dir} holds the {len(results)} of {len(profiles)} scenarios that "
                          f"finished (not run: {', '.join(not_run)})")
    return results


def run_meta(kind: str, results: list[ScenarioResult], wall_s: float, extra: dict | None = None) -> dict:
    """``run.json`` of a suite: what ran (controller, scenarios, episodes, seed), how long, where, plus ``extra``."""
    return {
        "kind": kind,
        "controller": results[0].summary["controller"] if results else None,
        "controller_config": _one_or_each({r.name: r.summary["controller_config"] for r in results}),
        "realism": _one_or_each({r.name: r.summary.get("realism") for r in results}),
        "scenarios": [r.name for r in results],
        "episodes": {r.name: r.summary["episodes"] for r in results},
        "seed": _one_or_each({r.name: r.summary["seed"] for r in results}),
        "wall_s": wall_s,
        "machine": platform.platform(),
        **(extra or {}),
    }
