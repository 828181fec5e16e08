"""The chase scenarios: a linear pad that runs straight away from the drone's start first."""

from __future__ import annotations

import numpy as np
import pytest

from tornadodrone.env import pad as padlib
from tornadodrone.env import rng
from tornadodrone.env.world import World
from tornadodrone.profiles import PadConfig, load_profile, resolve_scenarios


@pytest.mark.parametrize("scenario", ["chase", "chase-wd-8500"])
def test_chase_pad_runs_away_from_the_drone_start_for_three_seconds(scenario):
    prof = load_profile(resolve_scenarios(scenario)[0])
    assert prof.env.pad.linear_away_s >= 3.0
    world = World(prof.env, n=128, seed=3)
    world.reset()
    start_xy = world.pos[:, :2].copy()
    dist = [np.linalg.norm(world.pad.pos[:, :2] - start_xy, axis=1)]
    vel = []
    policy_dt = 1.0 / prof.env.policy_hz
    for _ in range(int(round(3.0 / policy_dt))):
        world.step(world.target)  # hover at the start
        vel.append(world.pad.vel.copy())
        dist.append(np.linalg.norm(world.pad.pos[:, :2] - start_xy, axis=1))
    vel, dist = np.array(vel), np.array(dist)
    assert np.all(np.diff(dist, axis=0) > 0)  # every step takes every pad farther away
    assert np.all(np.abs(vel) <= 0.46 + 1e-12)  # the per-component bound
    assert np.allclose(vel, vel[0])  # one straight run: no turn before 3 s
    assert np.allclose(np.linalg.norm(vel[0, :, :2], axis=1), 0.46)  # the profile's 0.46 m/s
    assert np.all(dist[-1] - dist[0] > 1.3)  # 0.46 m/s * 3 s, straight away


def test_chase_pad_turns_back_after_its_run():
    prof = load_profile(resolve_scenarios("chase")[0])
    world = World(prof.env, n=64, seed=5)
    world.reset()
    first = None
    for k in range(int(6.0 * prof.env.policy_hz)):
        world.step(world.target)
        if k == 0:
            first = world.pad.vel.copy()
    assert np.any(np.abs(world.pad.vel - first).max(axis=1) > 0.1)  # linear again: it turned


def test_linear_away_off_keeps_the_drawn_heading():
    seeds = np.arange(1, 33, dtype=np.uint64)
    pad = padlib.PadState(32)
    padlib.reset_pad(pad, np.arange(32), seeds, PadConfig(motions=["linear"]))
    assert np.array_equal(pad.heading, rng.uniform(seeds, 0, 5, 0.0, 2 * np.pi))


def _pad_velocities(cfg: PadConfig, n: int = 64, steps: int = 600, dt_s: float = 1 / 30) -> np.ndarray:
    """(steps, n, 3) pad velocities of ``n`` episodes stepped at the policy rate."""
    seeds = np.arange(1, n + 1, dtype=np.uint64)
    pad = padlib.PadState(n)
    padlib.reset_pad(pad, np.arange(n), seeds, cfg)
    out = []
    for k in range(steps):
        padlib.update_pad(pad, np.full(n, k * dt_s), dt_s, seeds, cfg)
        pad.pos += pad.vel * dt_s
        out.append(pad.vel.copy())
    return np.array(out)


def test_a_stopping_pad_stops_dead_at_a_change_and_sets_off_again_at_the_next():
    go = _pad_velocities(PadConfig(motions=["linear"]))
    stop = _pad_velocities(PadConfig(motions=["linear"], stop_prob=1.0))
    speed = np.linalg.norm(stop[..., :2], axis=2)
    at_rest = speed < 1e-12
    assert not at_rest[0].any() and at_rest.any(axis=0).all()  # every pad sets off, and every one stops
    starts = np.flatnonzero(at_rest[1:, 0] & ~at_rest[:-1, 0])  # pad 0: from moving to rest within one step
    assert len(starts) >= 1 and speed[starts[0], 0] > 0.09  # abrupt: from its full speed (>= 0.1 m/s) to 0
    assert (~at_rest[1:] & at_rest[:-1]).any(axis=0).all()  # and it sets off again: never two stops in a row
    assert np.array_equal(go[: starts[0] + 1, 0], stop[: starts[0] + 1, 0])  # the same path up to the first stop
    assert np.array_equal(go, _pad_velocities(PadConfig(motions=["linear"], stop_prob=0.0)))  # off: unchanged
