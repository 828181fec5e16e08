"""Run a controller through several scenarios into one run folder (``RUN/<scenario>/...``)."""

from __future__ import annotations

import json
import platform
import time
from collections.abc import Callable
from pathlib import Path

from tornadodrone.evaluation.runner import Controller, ScenarioResult, run_scenario
from tornadodrone.profiles import Profile

ControllerFactory = Callable[[Profile], Callable[[int, float], Controller]]


def scenario_dirname(name: str) -> str:
    return name.lower()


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
    """Evaluate every profile; write ``out_dir/run.json`` describing the run and one folder per scenario."""
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    results = []
    for prof in profiles:
        step = (lambda t, T, name=prof.name: on_step(name, t, T)) if on_step else None
        kwargs = {"make_world": make_world} if make_world else {}
        folder = out_dir / scenario_dirname(prof.name)
        results.append(run_scenario(prof, controller_for(prof), episodes, seed, folder, step, **kwargs))
    meta = {
        "kind": kind,
        "controller": results[0].summary["controller"] if results else None,
        "scenarios": [r.name for r in results],
        "episodes": episodes,
        "seed": seed,
        "wall_s": time.perf_counter() - t0,
        "machine": platform.platform(),
        **(extra or {}),
    }
    (out_dir / "run.json").write_text(json.dumps(meta, indent=2))
    return results
