"""Throughput benchmarks of the worlds and the VecEnv (figures are medians of repeats)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from tornadodrone.env.vec_env import TornadoVecEnv
from tornadodrone.env.world import World
from tornadodrone.profiles import EnvConfig, PadConfig

# Every pad-motion family and the impeller on, so the benchmark pays for all the physics.
BENCH_CFG = EnvConfig(pad=PadConfig(motions=["static", "linear", "curved", "complex"]))
BENCH_SUBSTEPS = BENCH_CFG.substeps  # physics steps per policy step (dsl, 240 Hz / 30 Hz)


class BenchResult(NamedTuple):
    name: str
    n: int
    rate: float  # median per second
    unit: str


def _median_rate(run, count: int, repeats: int) -> float:
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        rates.append(count / (time.perf_counter() - t0))
    return statistics.median(rates)


def bench_cfg(controller: str = "dsl", realism: str | dict | None = None) -> EnvConfig:
    """:data:`BENCH_CFG` flying ``controller`` at its own physics rate and rotor lag, impeller at 8500 rpm.

    ``realism``: a realism (a name, or ``{base: name, ...}``) instead of the default (none).
    """
    env = BENCH_CFG.model_dump(exclude_unset=True)
    env["controller"] = controller
    if realism is not None:
        env["realism"] = realism
    env.setdefault("wind", {})["impeller"] = {"rpm": 8500.0}
    return EnvConfig.model_validate(env)


def world_rate(
    n: int, policy_steps: int, repeats: int = 5, world_cls=World, controller: str = "dsl", realism: str | None = None
) -> float:
    """Physics drone-steps/s of ``world_cls`` with ``controller`` in the loop (n drones).

    Each policy step is ``physics_hz / policy_hz`` physics steps on average (8 at dsl's 240 Hz /
    30 Hz, 33.3 at crazyflie-pid's 1000 Hz), so the policy drone-steps/s are this divided by
    that ratio (:func:`run_all` reports both).
    """
    cfg = bench_cfg(controller, realism)
    world = world_cls(cfg, n=n, seed=0)
    world.reset()
    target = world.pos.copy()
    world.step(target)  # compile / warm up

    def run():
        for _ in range(policy_steps):
            world.step(target)

    rate = _median_rate(run, n * policy_steps * cfg.physics_hz / cfg.policy_hz, repeats)
    if hasattr(world, "close"):
        world.close()
    return rate


# The scenarios' realism: every term of `calibrated` but the calibration flights' payload.
SCENARIO_REALISM = {"base": "calibrated", "payload_kg": 0.0}


def realism_rates(n: int = 4096, policy_steps: int = 6, rounds: int = 5) -> dict[str, float]:
    """Policy drone-steps/s of crazyflie-pid worlds with the ``ideal`` realism and the scenarios' calibrated one.

    The drones circle (0.3 m radius, a new setpoint each policy step): a drone hovering perfectly
    still makes every branch of the controller predictable and flatters the ideal world. The two
    worlds are timed in alternation, ``rounds`` times each, so that both see the same machine;
    the figures are medians, and ``ratio`` is calibrated over ideal.
    """
    rates: dict[str, list[float]] = {"ideal": [], "calibrated": []}
    worlds = {}
    for name in rates:
        cfg = bench_cfg("crazyflie-pid", "ideal" if name == "ideal" else SCENARIO_REALISM)
        w = World(cfg, n=n, seed=0)
        w.reset()
        w.step(w.pos.copy())  # compile / warm up
        worlds[name] = (w, w.pos.copy())
    phase = np.random.default_rng(0).uniform(0.0, 2 * np.pi, n)
    for r in range(rounds):
        for name, (w, start) in worlds.items():
            t0 = time.perf_counter()
            for k in range(policy_steps):
                a = phase + 0.2 * (r * policy_steps + k)
                w.step(start + 0.3 * np.stack([np.cos(a), np.sin(a), np.zeros(n)], axis=1))
            rates[name].append(n * policy_steps / (time.perf_counter() - t0))
    out = {k: statistics.median(v) for k, v in rates.items()}
    out["ratio"] = out["calibrated"] / out["ideal"]
    return out


def vecenv_rate(n_envs: int, steps: int, repeats: int = 5) -> float:
    """Env steps/s through the VecEnv with random actions (auto-resets included)."""
    env = TornadoVecEnv(BENCH_CFG, n_envs, seed=0)
    env.reset()
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, n_envs, 3)).astype(np.float32)
    env.step(actions[0])

    def run():
        for a in actions:
            env.step(a)

    return _median_rate(run, n_envs * steps, repeats)


def run_all(quick: bool = False, on_progress: Callable[[int, int, str], None] | None = None) -> list[BenchResult]:
    """The issue's figures: numpy world at N = 1, 64, 1024, 4096; PyBullet at N = 1; VecEnv.

    ``on_progress(done, total, what)`` is called after each of the 13 measurements.
    """
    from tornadodrone.env.bullet import BulletWorld

    scale = 0.2 if quick else 1.0
    results = []
    done, total = [0], 13

    def step(what: str) -> None:
        done[0] += 1
        if on_progress is not None:
            on_progress(done[0], total, what)

    policy = f"policy drone-steps/s ({BENCH_CFG.policy_hz} Hz, {BENCH_SUBSTEPS} substeps)"
    for controller in ("dsl", "crazyflie-pid"):
        cfg = bench_cfg(controller)
        ratio = cfg.physics_hz / cfg.policy_hz
        name = f"numpy world + {controller}"
        unit = f"policy drone-steps/s ({cfg.policy_hz} Hz over {cfg.physics_hz} Hz)"
        for n, steps in ((1, 2000), (64, 400), (1024, 60), (4096, 20)):
            steps = max(2, int(steps * scale * 8 / ratio))  # about the same wall time per figure
            rate = world_rate(n, steps, controller=controller)
            results.append(BenchResult(name, n, rate, f"physics drone-steps/s ({cfg.physics_hz} Hz)"))
            results.append(BenchResult(name, n, rate / ratio, unit))
            step(f"{name}, N = {n}")
    real = realism_rates(4096, max(2, int(6 * scale)))
    unit = "policy drone-steps/s (crazyflie-pid, 30 Hz over 1000 Hz)"
    results.append(BenchResult("realism ideal", 4096, real["ideal"], unit))
    results.append(BenchResult("realism calibrated", 4096, real["calibrated"], unit))
    results.append(BenchResult("realism calibrated/ideal", 4096, real["ratio"], "ratio (same run)"))
    step("realism ideal and calibrated")
    rate = world_rate(1, max(2, int(60 * scale)), 3, BulletWorld)
    results.append(BenchResult("pybullet world + PID", 1, rate, "physics drone-steps/s"))
    results.append(BenchResult("pybullet world + PID", 1, rate / BENCH_SUBSTEPS, policy))
    step("pybullet world")
    for n in (1, 32, 1024):
        rate = vecenv_rate(n, max(2, int(20000 * scale) // n))
        results.append(BenchResult("VecEnv (obs+reward)", n, rate, "env-steps/s"))
        step(f"VecEnv, N = {n}")
    return results
