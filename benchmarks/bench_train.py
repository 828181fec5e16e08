"""Where a training second goes: `python benchmarks/bench_train.py [--steps N] [--profile tornado]`.

Trains the profile twice for ``--steps`` env steps each, in temporary folders, through ``tornado
train``'s own code: first with the learner settings the bundled recipe had before (``PREVIOUS``:
a 256-256 network on one torch thread, 400 k steps, and then a guidance tune of its own), then as
the profile says. Evaluation cadence is scaled to the short run (one evaluation inside it, at the
profile's own cost per call). Each phase is timed by wrapping the methods that do it:

- world step: the batched World's kernel (``World.step`` and the in-place resets);
- observation and reward: the rest of the VecEnv's ``step_wait`` (measure, normalise, reward, infos);
- actor inference: the actor's forward pass while collecting (SB3's ``predict``);
- replay write and replay sampling: the ``ReplayBuffer``'s ``add`` and ``sample``;
- gradient steps: ``TD3.train`` less its replay sampling;
- evaluation, checkpoints and progress logging: the training callback's.

Prints one table per setting, env-steps/s and gradient-steps/s, the share of the world against
the learner, and the speed-up (wall time per env step, and the projected training wall time at
each setting's own step count). Threads: ``train.torch_threads`` of each, as ``tornado train``.
"""

from __future__ import annotations

import argparse
import functools
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from stable_baselines3 import TD3
from stable_baselines3.common.buffers import ReplayBuffer

from tornadodrone.env.vec_env import TornadoVecEnv
from tornadodrone.env.world import World
from tornadodrone.policy import train as train_mod
from tornadodrone.profiles import load_profile, resolve_profile

# The bundled recipe's learner before the fast one (its guidance tune took another 14-16 min).
PREVIOUS = {"net_arch": [256, 256], "torch_threads": 1, "steps": 400_000, "eval_every_steps": 50_000}
PHASES = ("world step", "observation and reward", "actor inference", "replay write", "replay sampling",
          "gradient steps", "evaluation", "checkpoints", "progress logging")  # fmt: skip


class Timer:
    """Seconds per phase, nested phases subtracted from their parent."""

    def __init__(self) -> None:
        self.total: dict[str, float] = defaultdict(float)
        self.stack: list[list] = []

    def wrap(self, owner: type, name: str, phase: str) -> None:
        fn = getattr(owner, name)

        @functools.wraps(fn)
        def timed(*args, **kwargs):
            self.stack.append([phase, 0.0])
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                dt = time.perf_counter() - t0
                _, inner = self.stack.pop()
                self.total[phase] += dt - inner
                if self.stack:
                    self.stack[-1][1] += dt

        setattr(owner, name, timed)


def instrument(timer: Timer) -> None:
    timer.wrap(World, "step", "world step")
    timer.wrap(World, "reset", "world step")
    timer.wrap(TornadoVecEnv, "step_wait", "observation and reward")
    timer.wrap(TD3, "predict", "actor inference")
    timer.wrap(ReplayBuffer, "add", "replay write")
    timer.wrap(ReplayBuffer, "sample", "replay sampling")
    timer.wrap(TD3, "train", "gradient steps")
    timer.wrap(train_mod._Run, "evaluate", "evaluation")
    timer.wrap(train_mod._Run, "checkpoint", "checkpoints")
    timer.wrap(train_mod._Run, "report", "progress logging")


def bench(label: str, profile, steps: int, timer: Timer) -> dict:
    tc = profile.train
    full_steps = tc.steps
    # One evaluation inside the short run, at the profile's own cost per call; no final evaluation.
    tc = tc.model_copy(update={"steps": steps, "eval_every_steps": max(steps // 2, 1),
                               "learning_starts": min(tc.learning_starts, steps // 4)})  # fmt: skip
    profile = profile.model_copy(update={"train": tc})
    timer.total.clear()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        result = train_mod.train(profile, Path(tmp) / "run")
        wall = time.perf_counter() - t0
    grad_steps = max(0, result.steps - tc.learning_starts) // tc.n_envs * tc.gradient_steps
    return {"name": label, "wall_s": wall, "steps": result.steps, "phases": dict(timer.total),
            "grad_steps": grad_steps, "full_steps": full_steps, "tc": tc}  # fmt: skip


def show(r: dict) -> None:
    wall, ph = r["wall_s"], r["phases"]
    other = wall - sum(ph.values())
    tc = r["tc"]
    print(f"\n{r['name']}: {r['steps']} env steps, {tc.n_envs} envs, {tc.gradient_steps} gradient steps per "
          f"VecEnv step, batch {tc.batch_size}, net {list(tc.net_arch)}, "
          f"{tc.torch_threads} torch thread(s)")  # fmt: skip
    print(f"  {'phase':<24} {'s':>8} {'share':>7}")
    for phase in (*PHASES, "other (SB3 loop, callbacks)"):
        s = ph.get(phase, 0.0) if phase in PHASES else other
        print(f"  {phase:<24} {s:8.2f} {100 * s / wall:6.1f}%")
    print(f"  {'total':<24} {wall:8.2f}")
    world = ph.get("world step", 0.0) + ph.get("observation and reward", 0.0)
    learner = sum(ph.get(p, 0.0) for p in ("actor inference", "replay write", "replay sampling", "gradient steps"))
    update_s = max(ph.get("gradient steps", 0.0) + ph.get("replay sampling", 0.0), 1e-9)
    print(f"  env-steps/s {r['steps'] / wall:.0f}; gradient-steps/s {r['grad_steps'] / update_s:.0f}; "
          f"world (with observation and reward) {100 * world / wall:.1f}% of the wall time, "
          f"learner {100 * learner / wall:.1f}%")  # fmt: skip


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=40_000, help="env steps per setting (default 40000)")
    ap.add_argument("--profile", default="tornado", help="training profile (default: tornado)")
    args = ap.parse_args()
    timer = Timer()
    instrument(timer)
    profile = load_profile(resolve_profile(args.profile, "train"))
    previous = profile.model_copy(update={"train": profile.train.model_copy(update=PREVIOUS)})
    ref = bench("previous learner", previous, args.steps, timer)
    new = bench(profile.name, profile, args.steps, timer)
    for r in (ref, new):
        show(r)
    per_ref, per_new = ref["wall_s"] / ref["steps"], new["wall_s"] / new["steps"]
    print(f"\nwall per env step: {ref['name']} {1e3 * per_ref:.2f} ms, {new['name']} {1e3 * per_new:.2f} ms "
          f"(x{per_ref / per_new:.1f} faster)")  # fmt: skip
    full_ref, full_new = per_ref * ref["full_steps"], per_new * new["full_steps"]
    print(f"projected training wall at each setting's own steps: {ref['name']} {ref['full_steps']} steps "
          f"{full_ref / 60:.1f} min, {new['name']} {new['full_steps']} steps {full_new / 60:.1f} min "
          f"(x{full_ref / full_new:.1f})")  # fmt: skip
