"""gymnasium conventions: registration on import, scenarios with the bundled contract, rendering, vector entry point."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode, VectorEnv

import tornadodrone  # noqa: F401  (registers TornadoLanding-v0)
from tornadodrone.policy import BUNDLED_POLICY, Agent


def test_import_registers_the_env_and_its_vector_entry_point():
    spec = gym.spec("TornadoLanding-v0")
    assert spec.vector_entry_point is not None


def test_scenario_gives_the_paper_world_with_the_bundled_action_scale():
    env = gym.make("TornadoLanding-v0", scenario="lmpl")
    cfg = env.unwrapped.cfg
    assert cfg.pad.motions == ["linear"]
    assert cfg.realism.mocap_noise_m > 0 and cfg.realism.latency_s > 0
    bundled = Agent.load(BUNDLED_POLICY)
    assert (cfg.action_scale_m, cfg.action_mode) == (bundled.action_scale_m, bundled.action_mode)
    assert cfg.observation == bundled.observation
    env.close()


def test_unknown_scenario_is_refused_by_name():
    with pytest.raises(ValueError, match="nope: no such scenario"):
        gym.make("TornadoLanding-v0", scenario="nope")


def test_check_env_passes():
    env = gym.make("TornadoLanding-v0", scenario="spl", render_mode="rgb_array")
    check_env(env.unwrapped)
    env.close()


def test_rgb_array_render_draws_the_scene():
    env = gym.make("TornadoLanding-v0", scenario="spl-wd-8500", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    for _ in range(20):
        env.step(np.array([0.5, 0.0, -0.5], np.float32))
    later = env.render()
    assert first.shape == (480, 480, 3) and first.dtype == np.uint8
    assert (first < 250).any(axis=2).mean() > 0.02  # something drawn, not a blank canvas
    assert not np.array_equal(first, later)  # the drone moved, the time changed
    env.close()


def test_human_render_runs_headless():
    env = gym.make("TornadoLanding-v0", scenario="spl", render_mode="human")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    assert env.render() is None
    env.close()


def test_make_vec_returns_the_batched_world_with_same_step_autoreset():
    envs = gym.make_vec("TornadoLanding-v0", num_envs=8, vectorization_mode="vector_entry_point", scenario="spl")
    assert isinstance(envs, VectorEnv) and envs.num_envs == 8
    assert envs.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert envs.unwrapped.world.n == 8
    obs, _ = envs.reset(seed=4)
    assert obs.shape == (8, 15) and envs.observation_space.contains(obs)
    ended = np.zeros(8, bool)
    for _ in range(envs.unwrapped.cfg.max_policy_steps + 1):
        obs, rew, term, trunc, info = envs.step(np.tile([0.0, 0.0, 1.0], (8, 1)).astype(np.float32))
        assert rew.shape == term.shape == trunc.shape == (8,)
        if info:
            done = term | trunc
            assert np.array_equal(info["_final_obs"], done)
            for i in np.flatnonzero(done):
                assert info["final_obs"][i].shape == (15,)
                assert not np.array_equal(info["final_obs"][i], obs[i])  # obs is the next episode's first
                assert info["final_info"][i]["status"] in ("CRASHED", "FLYING", "SUCCESS", "LANDED")
            ended |= done
        if ended.all():
            break
    assert ended.all()  # flying up out of the arena ends every episode
    envs.close()


def test_vector_reset_seed_is_reproducible():
    def first_obs(seed):
        envs = gym.make_vec("TornadoLanding-v0", num_envs=3, vectorization_mode="vector_entry_point", scenario="lmpl")
        return envs.reset(seed=seed)[0]

    assert np.array_equal(first_obs(7), first_obs(7))
    assert not np.array_equal(first_obs(7), first_obs(8))
