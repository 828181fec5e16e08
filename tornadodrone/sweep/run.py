"""``run_sweep``: every trial is our own :func:`~tornadodrone.policy.train.train` in a Ray Tune trial.

A trial writes an ordinary training run folder (``SWEEP/trials/<trial_id>/train/``) and reports
each periodic evaluation to Tune as it lands in ``evals.csv``. A sweep killed at any point
resumes from its own files, never from Tune's pickled experiment state (``ray/`` is removed
unread: loading a file runs no code): the trial folders say which trials finished, which to
continue from their training checkpoint (``train(resume=True)``, so finished evaluations are not
redone), and, with the sweep profile, which grid points never started. An ``optuna`` search
resumes with a fresh searcher for the trials its budget has left.
"""

from __future__ import annotations

import collections
import contextlib
import csv
import itertools
import json
import os
import shutil
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import yaml

from tornadodrone.errors import BadInputError
from tornadodrone.profiles import dump_profile, parse_profile
from tornadodrone.sweep.cluster import require_extra
from tornadodrone.sweep.config import SweepProfile, load_sweep_profile, trial_profile
from tornadodrone.sweep.results import SweepError, read_trial_record, score, write_results

RAY_DIR = "ray"  # Tune's experiment folder inside the sweep folder (never read back)
PLANNED = "planned"  # a resumed sweep's param space: grid_search over explicit trial configs
TRIAL_ID = "trial_id"  # in a planned config: the trial folder to continue
TRAIN_DIR = "train"  # a trial's training run folder, beside its trial.json


class _EvalFeed:
    """Reports the rows that appear in a training run's ``evals.csv`` to Tune, each once."""

    def __init__(self, path: Path, report: Callable[[dict], None]) -> None:
        self.path, self.report = path, report
        self.seen = 0  # a resumed trial runs in a new Tune experiment: its earlier rows are reported again

    def _rows(self) -> list[dict]:
        if not self.path.is_file():
            return []
        with self.path.open(newline="") as f:
            return list(csv.DictReader(f))

    def poll(self, hold_from_steps: int | None = None) -> None:
        """Report new rows; with ``hold_from_steps``, keep back rows at or past that many steps.

        The last evaluation is held until ``train`` has written its final files: a scheduler
        that sees a trial reach its budget stops (kills) it at once.
        """
        rows = self._rows()
        if hold_from_steps is not None:
            rows = [r for r in rows if int(r["steps"]) < hold_from_steps]
        for row in rows[self.seen :]:
            steps, wall = int(row["steps"]), float(row["wall_s"])
            success, offset = float(row["mean"]), float(row["offset_cm"])
            self.report({"steps": steps, "score": score(success, offset), "success": success, "offset_cm": offset,
                         "wall_s": wall, "steps_per_s": steps / wall if wall > 0 else 0.0})  # fmt: skip
        self.seen = len(rows)


def trial_fn(config: dict, sweep_dir: str, base: dict, steps: int | None, torch_threads: int) -> None:
    """One Tune trial: build its profile, train (or resume) in its folder, report evaluations."""
    from ray import tune

    from tornadodrone.policy.checkpoint import CheckpointError, find_checkpoint
    from tornadodrone.policy.train import train

    config = dict(config.get(PLANNED, config))  # a resumed sweep's trials come as an explicit list
    trial_id = config.pop(TRIAL_ID, None) or tune.get_context().get_trial_id()
    folder = Path(sweep_dir) / "trials" / trial_id
    run_dir = folder / TRAIN_DIR
    params = {k: v for k, v in config.items() if k != "seed"}
    profile = trial_profile(parse_profile(base), params, int(config["seed"]), steps, torch_threads, trial_id)
    try:
        resumed_from = int(find_checkpoint(run_dir).state["num_timesteps"])
    except CheckpointError:  # never checkpointed (or the checkpoint is unreadable): start again from nothing
        resumed_from = None
        shutil.rmtree(run_dir, ignore_errors=True)
    folder.mkdir(parents=True, exist_ok=True)
    info = {"trial_id": trial_id, "seed": int(config["seed"]), "params": params,
            "resumed_from_steps": resumed_from or 0}  # fmt: skip
    (folder / "trial.json").write_text(json.dumps(info, indent=2))
    feed = _EvalFeed(run_dir / "evals.csv", tune.report)
    total = profile.train.steps
    train(profile, run_dir, resume=resumed_from is not None, on_progress=lambda _p: feed.poll(hold_from_steps=total))
    feed.poll()  # the final evaluation lands after the last progress report


def _param_space(prof: SweepProfile) -> dict[str, Any]:
    from ray import tune

    space: dict[str, Any] = {"seed": tune.grid_search(prof.seeds) if prof.search.method == "grid" else prof.seeds[0]}
    for dotted, p in prof.search.space.items():
        if p.kind == "grid":
            space[dotted] = tune.grid_search(p.grid)
        elif p.kind == "choice":
            space[dotted] = tune.choice(p.choice)
        elif p.kind == "uniform":
            space[dotted] = tune.uniform(*p.uniform)
        elif p.kind == "loguniform":
            space[dotted] = tune.loguniform(*p.loguniform)
        else:
            space[dotted] = tune.randint(*p.randint)
    return space


def _trial_dirname(trial) -> str:
    return trial.trial_id


def _callbacks(log: Callable[[str], None]):
    from ray import tune

    class Progress(tune.Callback):
        """One line per evaluation and per finished trial (tests wait on these lines)."""

        def on_trial_result(self, iteration, trials, trial, result, **info) -> None:
            log(f"trial {trial.trial_id} eval: {result['steps']} steps, success {result['success']:.3f}, "
                f"offset {result['offset_cm']:.2f} cm, score {result['score']:.4f}")  # fmt: skip

        def on_trial_complete(self, iteration, trials, trial, **info) -> None:
            log(f"trial {trial.trial_id} done")

    return [Progress()]


# reuse_actors: a finished trial's worker process runs the next trial, so torch and SB3 are
# imported once per worker rather than once per trial (~4 s each on this machine).
def _tuner(prof: SweepProfile, base_data: dict, sweep_dir: Path, log, planned: list[dict] | None = None,
           samples: int | None = None):  # fmt: skip
    """A Tune experiment: the profile's search (``samples`` trials), or exactly the ``planned`` trial configs."""
    from ray import tune
    from ray.tune.schedulers import ASHAScheduler

    trainable = tune.with_resources(
        tune.with_parameters(trial_fn, sweep_dir=str(sweep_dir), base=base_data, steps=prof.steps,
                             torch_threads=prof.resources.torch_threads),  # fmt: skip
        {"cpu": prof.resources.cpus},
    )
    search = None
    if planned is None and prof.search.method == "optuna":
        from ray.tune.search.optuna import OptunaSearch

        search = OptunaSearch(seed=prof.seeds[0])  # TPE, Optuna's default sampler
    scheduler = None
    if prof.early_stop is not None:
        total = prof.steps or parse_profile(base_data).train.steps
        scheduler = ASHAScheduler(time_attr="steps", max_t=total, grace_period=prof.early_stop.grace_steps,
                                  reduction_factor=prof.early_stop.reduction_factor)  # fmt: skip
    return tune.Tuner(
        trainable,
        param_space={PLANNED: tune.grid_search(planned)} if planned is not None else _param_space(prof),
        tune_config=tune.TuneConfig(metric="score", mode="max", search_alg=search, scheduler=scheduler,
                                    num_samples=1 if planned is not None else samples or prof.search.trials,
                                    trial_dirname_creator=_trial_dirname,
                                    max_concurrent_trials=prof.resources.max_concurrent,
                                    reuse_actors=True),  # fmt: skip
        run_config=tune.RunConfig(name=RAY_DIR, storage_path=str(sweep_dir), verbose=0, callbacks=_callbacks(log)),
    )


def _print(line: str) -> None:
    print(line, flush=True)


def run_sweep(
    profile_path: Path | None,
    out_dir: Path | None = None,
    address: str | None = None,
    resume: Path | None = None,
    log: Callable[[str], None] = _print,
) -> dict:
    """Run (or resume) a sweep; write its results folder; return ``sweep.json``'s content.

    Args:
        profile_path: the sweep profile (ignored with ``resume``: the folder's sweep.yaml is used).
        out_dir: the sweep folder (default ``runs/sweep-<name>-<time>``).
        address: Ray address (``auto``, ``ray://HOST:10001``); None starts a local Ray.
        resume: a sweep folder to continue (see the module docstring: from its trial folders).
        log: receives one line per evaluation and per finished trial.

    Raises:
        MissingExtraError: Ray Tune (or, for an ``optuna`` search, Optuna) is not installed;
            raised before any folder is made or Ray is started.
    """
    from tornadodrone.sweep.cluster import connect

    made: Path | None = None  # the top folder this call creates for a new sweep
    if resume is not None:
        sweep_dir = Path(resume).resolve()
        if not (sweep_dir / "sweep.yaml").is_file() or not (sweep_dir / "base.yaml").is_file():
            raise BadInputError(f"{resume}: not a sweep folder to resume (no sweep.yaml and base.yaml)")
        prof, base = load_sweep_profile(sweep_dir / "sweep.yaml")
        require_sweep_extra(prof)
    else:
        prof, base = load_sweep_profile(profile_path)
        require_sweep_extra(prof)
        sweep_dir = Path(out_dir or Path("runs") / f"sweep-{prof.name}-{time.strftime('%Y%m%d-%H%M%S')}").resolve()
        if (sweep_dir / "sweep.yaml").exists() or (sweep_dir / RAY_DIR).exists():
            raise BadInputError(f"{sweep_dir}: already holds a sweep (use --resume {sweep_dir})")
        if sweep_dir.is_dir() and any(sweep_dir.iterdir()):
            raise BadInputError(f"{sweep_dir}: already holds files (a sweep needs an empty or new --out)")
        if sweep_dir.exists() and not sweep_dir.is_dir():
            raise BadInputError(f"{sweep_dir}: exists and is not a folder")
        made = next((p for p in (*reversed(sweep_dir.parents), sweep_dir) if not p.exists()), None)
        sweep_dir.mkdir(parents=True, exist_ok=True)  # a bad --out fails here, before Ray starts
    t0 = time.perf_counter()
    plan = None
    if resume is not None:
        plan = resume_plan(prof, base, sweep_dir)
        shutil.rmtree(sweep_dir / RAY_DIR, ignore_errors=True)  # Tune's pickles: removed, never loaded
        if not plan.configs and not plan.new_samples:
            log("every trial had finished; nothing to run")
            return write_results(sweep_dir, time.perf_counter() - t0)
    try:
        connect(address)
    except BadInputError:
        if made is not None:  # an unreachable cluster leaves no half-made folder
            _remove_empty(sweep_dir, made)
        raise
    _check_cpus(prof, made, sweep_dir)
    if resume is None:
        dump_profile(base, sweep_dir / "base.yaml")
        resolved = prof.model_dump(mode="json") | {"base": "base.yaml"}
        (sweep_dir / "sweep.yaml").write_text(yaml.safe_dump(resolved, sort_keys=False))
    base_data = base.model_dump(mode="json")
    # Save Tune's experiment state often: it is small, and a kill then loses at most a second.
    os.environ.setdefault("TUNE_GLOBAL_CHECKPOINT_S", "1")
    if plan is None:
        grids = [_tuner(prof, base_data, sweep_dir, log).fit()]
    else:
        log(f"resuming: {len(plan.configs)} trial(s) to continue or start, {plan.new_samples} new sample(s)")
        grids = []
        if plan.configs:
            grids.append(_tuner(prof, base_data, sweep_dir, log, planned=plan.configs).fit())
        if plan.new_samples:
            grids.append(_tuner(prof, base_data, sweep_dir, log, samples=plan.new_samples).fit())
    errors = [r.error for results in grids for r in results if r.error is not None]
    if errors:
        log(f"{len(errors)} trial(s) failed; first: {str(errors[0]).splitlines()[0]}")
        print(errors[0], file=sys.stderr)
    return write_results(sweep_dir, time.perf_counter() - t0)


def _check_cpus(prof: SweepProfile, made: Path | None, sweep_dir: Path) -> None:
    """Refuse a trial that asks for more CPUs than the Ray cluster has: Tune would wait for them forever."""
    import ray

    have = float(ray.cluster_resources().get("CPU", 0.0))
    if prof.resources.cpus > have:
        if made is not None:
            _remove_empty(sweep_dir, made)
        raise BadInputError(f"resources.cpus {prof.resources.cpus:g}: a trial asks for more CPUs than the Ray "
                            f"cluster has ({have:g}); Tune would wait for them forever")  # fmt: skip


def require_sweep_extra(prof: SweepProfile) -> None:
    """Check that what ``prof`` runs on is installed: Ray Tune, and Optuna for an ``optuna`` search.

    Raises:
        MissingExtraError: one of them is missing (one line naming ``pip install 'tornadodrone[sweep]'``).
    """
    require_extra("ray.tune", "tornado sweep")
    if prof.search.method == "optuna":
        require_extra("optuna", "tornado sweep (search.method optuna)")


def _remove_empty(path: Path, top: Path) -> None:
    """Remove the empty folders from ``path`` up to ``top`` (one of its parents, or itself)."""
    for folder in (path, *path.parents):
        with contextlib.suppress(OSError):  # not empty, or gone: leave it
            folder.rmdir()
        if folder == top:
            return


class ResumePlan(NamedTuple):
    configs: list[dict]  # trial configs to run: unfinished trials (with their folder's id) and unstarted grid points
    new_samples: int  # optuna: trials the budget has left, for a fresh searcher


def _recorded_trials(sweep_dir: Path) -> list[dict]:
    """``trial.json`` of every trial folder, with ``finished`` (its training run wrote ``train.json``)."""
    found = []
    for folder in sorted((sweep_dir / "trials").glob("*")) if (sweep_dir / "trials").is_dir() else ():
        try:
            info = read_trial_record(folder)
        except SweepError:
            info = None
        if info is None:
            continue  # a trial killed before it wrote a whole trial.json: its grid point runs again
        found.append({**info, "finished": (folder / TRAIN_DIR / "train.json").is_file()})
    return found


def _grid_points(prof: SweepProfile) -> list[dict]:
    """Every config a grid sweep runs: repeats x seeds x grid values (other kinds drawn with the first seed)."""
    rng = np.random.default_rng(prof.seeds[0])
    names = list(prof.search.space)
    axes = [prof.search.space[n].grid if prof.search.space[n].kind == "grid" else [None] for n in names]
    points = []
    for _ in range(prof.search.trials):
        for seed in prof.seeds:
            for values in itertools.product(*axes):
                config = {"seed": seed}
                for name, value in zip(names, values, strict=True):
                    config[name] = value if value is not None else _draw(prof.search.space[name], rng)
                points.append(config)
    return points


def _draw(p, rng: np.random.Generator):
    if p.kind == "choice":
        return p.choice[int(rng.integers(len(p.choice)))]
    if p.kind == "uniform":
        return float(rng.uniform(*p.uniform))
    if p.kind == "loguniform":
        return float(np.exp(rng.uniform(np.log(p.loguniform[0]), np.log(p.loguniform[1]))))
    return int(rng.integers(p.randint[0], p.randint[1]))


def resume_plan(prof: SweepProfile, base, sweep_dir: Path) -> ResumePlan:
    """What a resumed sweep still has to run, from its trial folders and its profile alone."""
    recorded = _recorded_trials(sweep_dir)
    configs = [{"seed": t["seed"], **t["params"], TRIAL_ID: t["trial_id"]} for t in recorded if not t["finished"]]
    if prof.search.method == "optuna":
        return ResumePlan(configs, max(0, prof.search.trials - len(recorded)))
    grid = [n for n, p in prof.search.space.items() if p.kind == "grid"]
    key = lambda c: json.dumps([c["seed"], *(c[n] for n in grid)])  # noqa: E731 - a grid point's identity
    started = collections.Counter(key({"seed": t["seed"], **t["params"]}) for t in recorded
                                  if all(n in t["params"] for n in grid))  # fmt: skip
    for point in _grid_points(prof):
        if started[key(point)]:
            started[key(point)] -= 1
        else:
            configs.append(point)
    return ResumePlan(configs, 0)
