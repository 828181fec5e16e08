"""Train the landing agent: stable-baselines3 TD3 on the batched VecEnv.

``train(profile, out_dir)`` writes a training run folder:
    ``profile.yaml``          the resolved profile;
    ``progress.csv``          steps, wall time, steps/s, training-episode reward, length, success;
    ``evals.csv``             periodic evaluations (success per scenario, mean);
    ``tb/``                   TensorBoard: SB3's ``train/*`` losses, ``rollout/ep_rew_mean``,
                              ``rollout/ep_len_mean``, ``rollout/success_rate`` (VecMonitor, last
                              100 episodes) and ``time/fps`` at every progress report, ``eval/*``
                              at every evaluation (the last included); one point per tag and step;
    ``checkpoint/``           the latest resumable checkpoint (see :mod:`.checkpoint`);
    ``actors/``               the actor at every evaluation (``step_<steps>.safetensors``);
    ``best.safetensors``      the actor with the best mean evaluation success (ties: smaller offset);
    ``final.safetensors``     the actor at the end;
    ``train.json``            steps, wall time, machine, best evaluation.

A new run needs an empty (or missing) folder: ``train`` never writes into another run. A
resumed run keeps its profile and seed (a differing one is refused), restarts from its
checkpoint (``checkpoint.old`` if only that one is intact) and first cuts ``progress.csv``,
``evals.csv`` and ``actors/`` back to the checkpoint's step, so that no row or actor survives
from the stretch that is trained again.
"""

from __future__ import annotations

import csv
import json
import logging
import os
import platform
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch
from stable_baselines3 import TD3
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from tornadodrone.env import physics
from tornadodrone.env.vec_env import TornadoVecEnv
from tornadodrone.errors import BadInputError, Interrupted
from tornadodrone.evaluation.runner import machine_memory_bytes, run_scenario
from tornadodrone.outdir import lock_folder, prepare_output_folder
from tornadodrone.policy.actor import MlpActor
from tornadodrone.policy.agent import Agent, training_meta
from tornadodrone.policy.checkpoint import Checkpoint, apply_checkpoint, find_checkpoint, save_checkpoint
from tornadodrone.profiles import (
    MAX_TRAIN_STEPS,
    SEED_MAX,
    Profile,
    ProfileError,
    StartConfig,
    dump_profile,
    load_profile,
    parse_profile,
    resolve_scenarios,
)

log = logging.getLogger(__name__)

EVAL_SEED = 1000  # evaluation episodes during training never coincide with `tornado eval`'s default seed


class TrainProgress(NamedTuple):
    steps: int
    total: int
    steps_per_s: float
    mean_reward: float
    success_rate: float
    eval_success: float
    phase: str = "learning"  # "random actions" before train.learning_starts, "learning", "evaluating"


class TrainResult(NamedTuple):
    folder: Path
    steps: int
    wall_s: float
    best_eval_success: float


def build_model(profile: Profile, env: VecEnv, seed: int, tb_dir: Path | None) -> TD3:
    """TD3 with SB3's MlpPolicy as the profile's ``train`` section says."""
    tc = profile.train
    physics.start_threads("workqueue")  # before torch's count: numba's OpenMP layer would reset it
    torch.set_num_threads(tc.torch_threads)
    policy_kwargs = {"net_arch": list(tc.net_arch), "activation_fn": torch.nn.ReLU}
    if tc.fused_adam:
        policy_kwargs["optimizer_kwargs"] = {"fused": True}
    model = TD3(
        "MlpPolicy",
        env,
        learning_rate=tc.learning_rate,
        buffer_size=tc.buffer_size,
        learning_starts=tc.learning_starts,
        batch_size=tc.batch_size,
        tau=tc.tau,
        gamma=tc.gamma,
        train_freq=1,
        gradient_steps=tc.gradient_steps,
        policy_delay=tc.policy_delay,
        action_noise=NormalActionNoise(np.zeros(3), tc.action_noise * np.ones(3)) if tc.action_noise else None,
        policy_kwargs=policy_kwargs,
        seed=seed,
        device="cpu",
    )
    if tc.zero_init_actor:  # action 0 from the first step: a residual agent starts as its guidance law
        with torch.no_grad():
            for actor in (model.actor, model.actor_target):
                last = _linear_layers(actor)[-1]
                last.weight.zero_()
                last.bias.zero_()
    if tb_dir is not None:
        model.set_logger(configure(str(tb_dir), ["tensorboard"]))
    return model


def curriculum_start(profile: Profile, steps: int, total_steps: int) -> StartConfig:
    """Where training episodes start after ``steps`` of a run's ``total_steps`` env steps.

    ``env.start``; with ``train.curriculum`` set, each bound of the start ranges moves linearly
    from the curriculum's to ``env.start``'s over the first ``full_at * total_steps`` steps.
    """
    full, cur = profile.env.start, profile.train.curriculum
    if cur is None:
        return full
    f = min(1.0, steps / (cur.full_at * total_steps))

    def towards_full(first: tuple[float, float], last: tuple[float, float]) -> tuple[float, float]:
        return first[0] + f * (last[0] - first[0]), first[1] + f * (last[1] - first[1])

    return StartConfig(height_above_pad_m=towards_full(cur.height_above_pad_m, full.height_above_pad_m),
                       radius_m=towards_full(cur.radius_m, full.radius_m))  # fmt: skip


def _linear_layers(actor: torch.nn.Module) -> list[torch.nn.Linear]:
    """The Linear layers of an SB3 TD3 actor's ``mu`` network, input to output."""
    return [m for m in actor.mu if isinstance(m, torch.nn.Linear)]


def export_actor(model: TD3, profile: Profile, card: dict | None = None) -> MlpActor:
    """The deterministic actor of ``model`` as a pickle-free :class:`MlpActor`."""
    weights = [(m.weight.detach().numpy().copy(), m.bias.detach().numpy().copy()) for m in _linear_layers(model.actor)]
    return MlpActor(weights, {**training_meta(profile), "card": json.dumps(card or {})})


def evaluate_actor(actor: MlpActor, scenarios: list[Profile], episodes: int, seed: int = EVAL_SEED) -> dict[str, float]:
    """Success rate per scenario, their ``"mean"``, and ``"offset_cm"``: mean touchdown offset of successes."""
    out, offsets = {}, []
    agent = Agent.from_actor(actor, "the actor in training")
    for prof in scenarios:
        r = run_scenario(agent.fit(prof), lambda n, dt: agent, episodes, seed)
        out[prof.name] = r.summary["success_rate"]
        offsets.append(r.summary["precision_cm"]["mean"])
    out["mean"] = float(np.mean(list(out.values()))) if out else float("nan")
    out["offset_cm"] = float(np.nanmean(offsets)) if offsets and not np.all(np.isnan(offsets)) else float("nan")
    return out


class _TrainCallback(BaseCallback):
    """Episode statistics, periodic evaluation, best actor, checkpoints and progress reports."""

    def __init__(self, run: _Run) -> None:
        super().__init__()
        self.run = run

    def _on_training_start(self) -> None:
        n = self.training_env.num_envs
        self.ep_return = np.zeros(n)
        self.ep_len = np.zeros(n, dtype=int)

    def _on_step(self) -> bool:
        run = self.run
        rewards, dones, infos = self.locals["rewards"], self.locals["dones"], self.locals["infos"]
        self.ep_return += rewards
        self.ep_len += 1
        for i in np.flatnonzero(dones):
            run.finished.append((self.ep_return[i], self.ep_len[i], bool(infos[i].get("is_success", False))))
            self.ep_return[i], self.ep_len[i] = 0.0, 0
        return run.after_step(self.model)


class _Run:
    """State of one training run, shared by the callback and :func:`train`."""

    def __init__(self, profile: Profile, folder: Path, total: int, state: dict, on_progress,
                 env: TornadoVecEnv) -> None:  # fmt: skip
        self.profile, self.folder, self.total, self.env = profile, folder, total, env
        self.on_progress = on_progress
        self.finished: list[tuple[float, int, bool]] = []
        self.wall_before = state.get("wall_s", 0.0)
        self.best = state.get("best_eval_success", -1.0)
        self.best_offset = state.get("best_eval_offset_cm", float("inf"))
        self.best_step = state.get("best_eval_step")
        self.last_eval = state.get("last_eval_step", 0)
        self.eval_success = state.get("last_eval_success", float("nan"))
        self.t0 = time.perf_counter()
        self.last_ckpt = time.perf_counter()
        self.last_report = (time.perf_counter(), None)
        self.last_rate, self.last_reward, self.last_success = 0.0, float("nan"), float("nan")
        self.scenarios = [load_profile(p) for name in profile.train.eval_scenarios for p in resolve_scenarios(name)]
        self.last_dump = -1  # TensorBoard step of the last rollout/time dump (one point per step)
        self.progress_file = folder / "progress.csv"
        self.evals_file = folder / "evals.csv"

    @property
    def wall_s(self) -> float:
        return self.wall_before + time.perf_counter() - self.t0

    def state(self) -> dict:
        return {"wall_s": self.wall_s, "best_eval_success": self.best, "best_eval_offset_cm": self.best_offset,
                "best_eval_step": self.best_step, "last_eval_step": self.last_eval,
                "last_eval_success": self.eval_success}  # fmt: skip

    def after_step(self, model: TD3) -> bool:
        tc, now, steps = self.profile.train, time.perf_counter(), model.num_timesteps
        if tc.curriculum is not None:
            self.env.set_start(curriculum_start(self.profile, steps, self.total))
        if steps - self.last_eval >= tc.eval_every_steps:
            self.evaluate(model)
        if now - self.last_ckpt >= tc.checkpoint_every_s:
            self.checkpoint(model)
        if now - self.last_report[0] >= 2.0 and steps < self.total:  # the final report is train()'s, after the eval
            self.report(model)
        return True

    def evaluate(self, model: TD3) -> None:
        tc, steps = self.profile.train, model.num_timesteps
        if self.on_progress:
            self.on_progress(TrainProgress(steps, self.total, self.last_rate, self.last_reward, self.last_success,
                                           self.eval_success, "evaluating"))  # fmt: skip
        actor = export_actor(model, self.profile, {"steps": steps})
        result = evaluate_actor(actor, self.scenarios, tc.eval_episodes)
        self.last_eval, self.eval_success = steps, result["mean"]
        new = not self.evals_file.exists()
        with self.evals_file.open("a", newline="") as f:
            w = csv.writer(f)
            if new:
                w.writerow(["steps", "wall_s", *result.keys()])
            w.writerow([steps, round(self.wall_s, 1), *(round(v, 4) for v in result.values())])
        for name, value in result.items():  # eval/success_mean, eval/success_<scenario>, eval/offset_cm
            tag = "offset_cm" if name == "offset_cm" else f"success_{name}"
            model.logger.record(f"eval/{tag}", value)
        self.dump(model)
        log.info("evaluation at %d steps: mean success %.3f, offset %.2f cm", steps, result["mean"],
                 result["offset_cm"])  # fmt: skip
        card = {"steps": steps, "wall_s": round(self.wall_s, 1), "eval": result, "seed": self.profile.seed}
        actor = export_actor(model, self.profile, card)
        (self.folder / "actors").mkdir(exist_ok=True)
        actor.save(self.folder / "actors" / f"step_{steps:08d}.safetensors")
        # Best: highest mean success; among equals, the smaller mean touchdown offset.
        offset = result["offset_cm"] if np.isfinite(result["offset_cm"]) else float("inf")
        if result["mean"] > self.best or (result["mean"] == self.best and offset < self.best_offset):
            self.best, self.best_offset, self.best_step = result["mean"], offset, steps
            actor.save(self.folder / "best.safetensors")

    def dump(self, model: TD3) -> None:
        """Write every pending TensorBoard value at the current step, at most once per step.

        rollout/* (VecMonitor's episodes), time/fps, SB3's train/* losses and any eval/* recorded.
        """
        if model.num_timesteps == self.last_dump:
            return
        if model.ep_info_buffer is not None:  # learn() has run: SB3's own rollout and time summaries
            model.dump_logs()
        else:
            model.logger.dump(step=model.num_timesteps)
        self.last_dump = model.num_timesteps

    def checkpoint(self, model: TD3) -> None:
        save_checkpoint(model, self.folder / "checkpoint", self.state())
        self.last_ckpt = time.perf_counter()

    def report(self, model: TD3) -> None:
        now = time.perf_counter()
        recent = self.finished[-200:]
        mean_r = float(np.mean([r for r, _, _ in recent])) if recent else float("nan")
        mean_len = float(np.mean([n for _, n, _ in recent])) if recent else float("nan")
        succ = float(np.mean([s for _, _, s in recent])) if recent else float("nan")
        prev_t, prev_steps = self.last_report
        rate = (model.num_timesteps - prev_steps) / (now - prev_t) if prev_steps is not None else 0.0
        self.last_report = (now, model.num_timesteps)
        self.last_rate, self.last_reward, self.last_success = rate, mean_r, succ
        new = not self.progress_file.exists()
        with self.progress_file.open("a", newline="") as f:
            w = csv.writer(f)
            if new:
                w.writerow(["steps", "wall_s", "steps_per_s", "mean_reward", "mean_length", "success_rate", "episodes"])
            w.writerow([model.num_timesteps, round(self.wall_s, 1), round(rate, 1), round(mean_r, 3),
                        round(mean_len, 1), round(succ, 3), len(self.finished)])  # fmt: skip
        self.dump(model)
        if self.on_progress:
            phase = "random actions" if model.num_timesteps < self.profile.train.learning_starts else "learning"
            self.on_progress(TrainProgress(model.num_timesteps, self.total, rate, mean_r, succ, self.eval_success,
                                           phase))  # fmt: skip


def _first_difference(a: object, b: object, path: str = "") -> str | None:
    """Dotted path of the first field where two dumped profiles differ, or None when equal."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in dict.fromkeys([*a, *b]):
            found = _first_difference(a.get(key), b.get(key), f"{path}.{key}" if path else str(key))
            if found:
                return found
        return None
    return None if a == b else (path or "(top level)")


def _resume_profile(out_dir: Path, profile: Profile | None, seed: int | None) -> Profile:
    """The run's own profile; a ``profile`` or ``seed`` that differs from it is refused."""
    if not (out_dir / "profile.yaml").is_file():
        raise BadInputError(f"{out_dir}: not a training run (no profile.yaml)")
    run = load_profile(out_dir / "profile.yaml")
    if seed is not None and seed != run.seed:
        raise BadInputError(f"{out_dir}: --seed {seed} differs from the run's seed {run.seed}; a resumed run keeps it")
    if profile is not None:
        given = profile.model_copy(update={"seed": run.seed}).model_dump(mode="json")
        diff = _first_difference(given, run.model_dump(mode="json"))
        if diff:
            raise BadInputError(f"{out_dir}: --profile differs from the run's profile.yaml at {diff}; "
                                "a resumed run keeps its profile")
    return run


def _truncate_csv(path: Path, last_step: int) -> None:
    """Keep the header and the whole rows of ``path`` whose steps (first column) rise to at most ``last_step``."""
    if not path.is_file():
        return
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        return
    keep, prev = rows[:1], -1
    for row in rows[1:]:  # a row cut by a kill is shorter than the header: dropped
        if len(row) == len(rows[0]) and row[0].isdigit() and prev < int(row[0]) <= last_step:
            keep.append(row)
            prev = int(row[0])
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as f:
        csv.writer(f).writerows(keep)
    os.replace(tmp, path)


def _rewind_run(out_dir: Path, state: dict) -> None:
    """Cut logs and actors back to the checkpoint's step; put back the best actor it knew."""
    step = int(state["num_timesteps"])
    for name in ("progress.csv", "evals.csv"):
        _truncate_csv(out_dir / name, step)
    actors = out_dir / "actors"
    for path in actors.glob("step_*.safetensors") if actors.is_dir() else ():
        digits = path.stem.removeprefix("step_")
        if digits.isdigit() and int(digits) > step:
            path.unlink()
    best_step = state.get("best_eval_step")
    kept = actors / f"step_{best_step:08d}.safetensors" if isinstance(best_step, int) else None
    if kept is not None and kept.is_file():
        shutil.copyfile(kept, out_dir / "best.safetensors")


def _mlp_params(sizes: list[int]) -> int:
    """Weights and biases of a fully connected network with these layer sizes."""
    return sum((a + 1) * b for a, b in zip(sizes[:-1], sizes[1:], strict=True))


def train_memory_bytes(profile: Profile, obs_dim: int = 15, act_dim: int = 3) -> int:
    """About what training holds [bytes]: TD3's networks with their targets and Adam, and the replay buffer.

    float32 throughout. The actor and its twin critics each have a target copy (x2) and Adam's two
    moments (x2 more for the trained ones); the replay buffer keeps obs, next obs, action, reward
    and done per transition.
    """
    tc = profile.train
    params = _mlp_params([obs_dim, *tc.net_arch, act_dim]) + 2 * _mlp_params([obs_dim + act_dim, *tc.net_arch, 1])
    replay = tc.buffer_size * (2 * obs_dim + act_dim + 2)
    return 4 * (params * 5 + replay)  # weights, target, grads, two Adam moments


def _check_train_memory(profile: Profile, out_dir: Path) -> None:
    need, have = train_memory_bytes(profile), machine_memory_bytes()
    if have is not None and need > have / 2:
        tc = profile.train
        raise BadInputError(f"{out_dir}: train.net_arch {list(tc.net_arch)} with train.buffer_size {tc.buffer_size} "
                            f"needs about {need / 2**30:.1f} GiB, more than half of this machine's "
                            f"{have / 2**30:.1f} GiB; use a smaller network or buffer")  # fmt: skip


def _check_counts(steps: int | None, seed: int | None) -> None:
    if steps is not None and not 1 <= steps <= MAX_TRAIN_STEPS:
        raise BadInputError(f"steps must be in [1, {MAX_TRAIN_STEPS}], got {steps}")
    if seed is not None and not 0 <= seed <= SEED_MAX:
        raise BadInputError(f"seed must be in [0, {SEED_MAX}], got {seed}")


def train(
    profile: Profile | None,
    out_dir: Path,
    steps: int | None = None,
    seed: int | None = None,
    resume: bool = False,
    on_progress: Callable[[TrainProgress], None] | None = None,
) -> TrainResult:
    """Train (or, with ``resume``, continue training in ``out_dir``) and export the actors.

    Args:
        profile: the training profile; with ``resume`` it may be None (the run's own is used), and
            one that differs from the run's is refused.
        out_dir: the run folder: empty or missing for a new run, the run itself with ``resume``.
        steps: total env steps (default: the profile's ``train.steps``); at least 1.
        seed: overrides the profile's seed (a resumed run refuses a different one).

    Raises:
        BadInputError: a non-empty ``out_dir`` for a new run, a differing profile or seed, a bad count.
        CheckpointError: on resume, no intact checkpoint (the message names the bad file).
    """
    out_dir = Path(out_dir)
    _check_counts(steps, seed)
    ckpt: Checkpoint | None = None
    if resume:
        if out_dir.is_dir():
            lock_folder(out_dir)  # before reading the checkpoint another resume may be rewriting
        ckpt = find_checkpoint(out_dir)
        profile = _resume_profile(out_dir, profile, seed)
        _check_train_memory(profile, out_dir)
    else:
        if profile is None:
            raise BadInputError("train: a profile is needed for a new run")
        try:
            profile = parse_profile(profile.model_dump(mode="json") | ({} if seed is None else {"seed": seed}))
        except ProfileError as exc:
            raise BadInputError(f"--seed: {exc}") from None
        _check_train_memory(profile, out_dir)  # before the folder is made
        prepare_output_folder(out_dir, advice=f"continue that run with --resume {out_dir}")
        dump_profile(profile, out_dir / "profile.yaml")
    total = profile.train.steps if steps is None else steps
    # VecMonitor adds info["episode"] (return, length) that SB3 turns into rollout/ep_rew_mean and ep_len_mean;
    # the envs' info["is_success"] gives rollout/success_rate.
    world_env = TornadoVecEnv(profile.env, profile.train.n_envs, seed=profile.seed)
    env = VecMonitor(world_env)
    model = build_model(profile, env, profile.seed, out_dir / "tb")
    state = {}
    if ckpt is not None:
        state = apply_checkpoint(model, ckpt)
        _rewind_run(out_dir, state)
    run = _Run(profile, out_dir, total, state, on_progress, world_env)
    world_env.set_start(curriculum_start(profile, model.num_timesteps, total))  # before the first (resumed) reset
    probe = Agent.from_actor(export_actor(model, profile), f"{out_dir}: the actor trained with {profile.name}")
    table = [load_profile(p) for p in resolve_scenarios("table")] if profile.train.final_eval_episodes else []
    for scenario in [*run.scenarios, *table]:  # refuse a scenario the actor cannot fly before training, not after
        probe.check(scenario)
    remaining = max(0, total - model.num_timesteps)
    if remaining:
        try:
            model.learn(remaining, callback=_TrainCallback(run), reset_num_timesteps=not resume, log_interval=None)
        except KeyboardInterrupt:  # Ctrl-C or SIGTERM: keep what was learned since the last checkpoint
            run.checkpoint(model)
            model.logger.close()
            raise Interrupted(f"interrupted at {model.num_timesteps:,} steps; {out_dir}/checkpoint holds them: "
                                   f"continue with tornado train --resume {out_dir}") from None
    if run.last_eval != model.num_timesteps:
        run.evaluate(model)  # before the last report, so its eval/* and the rollout/* share the final dump
    run.report(model)
    run.checkpoint(model)
    card = {"steps": model.num_timesteps, "wall_s": round(run.wall_s, 1), "seed": profile.seed,
            "machine": platform.platform(), "eval_success": run.eval_success}  # fmt: skip
    export_actor(model, profile, card).save(out_dir / "final.safetensors")
    (out_dir / "train.json").write_text(json.dumps({**card, "best_eval_success": run.best}, indent=2))
    model.logger.close()  # flush the TensorBoard event file
    return TrainResult(out_dir, int(model.num_timesteps), run.wall_s, run.best)
