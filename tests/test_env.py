"""The gymnasium env and the SB3 VecEnv honour their contracts."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3 import TD3
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import tornadodrone.env  # noqa: F401  (registers TornadoLanding-v0)
from tornadodrone.env.landing_env import TornadoLandingEnv
from tornadodrone.env.observation import observation_scale, observe
from tornadodrone.env.vec_env import TornadoVecEnv
from tornadodrone.env.world import Status
from tornadodrone.profiles import EnvConfig, PadConfig, RealismConfig


def test_registered_env_passes_gymnasium_and_sb3_checkers():
    env = gym.make("TornadoLanding-v0")
    check_env(env.unwrapped)
    sb3_check_env(env.unwrapped)


def test_reset_with_seed_is_reproducible():
    a, b = TornadoLandingEnv(), TornadoLandingEnv()
    oa, _ = a.reset(seed=7)
    ob, _ = b.reset(seed=7)
    np.testing.assert_array_equal(oa, ob)
    for _ in range(20):
        ra = a.step(np.array([0.3, -0.2, -0.5]))
        rb = b.step(np.array([0.3, -0.2, -0.5]))
        np.testing.assert_array_equal(ra[0], rb[0])
        assert ra[1] == rb[1]


def test_action_moves_pid_target_by_a_tenth():
    env = TornadoLandingEnv()
    env.reset(seed=0)
    start = env.world.pos.copy()
    env.step(np.array([1.0, -1.0, 0.5]))
    np.testing.assert_allclose(env.world.target, start + [[0.1, -0.1, 0.05]])


def test_observation_is_scaled_relative_state():
    cfg = EnvConfig()
    env = TornadoLandingEnv(cfg)
    obs, _ = env.reset(seed=3)
    w = env.world
    expected_rel = (w.pad.pos[0] - w.pos[0]) / observation_scale(cfg.observation)[9:12]
    np.testing.assert_allclose(obs[9:12], np.clip(expected_rel, -1, 1), rtol=1e-6)
    noisy = observe(w, cfg.observation, RealismConfig(mocap_noise_m=0.01))
    assert 0 < np.abs(noisy[0, 9:12] - obs[9:12]).max() < 0.05


def test_descending_onto_pad_terminates_with_success_and_bonus():
    env = TornadoLandingEnv(EnvConfig())
    env.reset(seed=1)
    w = env.world
    w.pos[0] = w.pad.pos[0] + [0.0, 0.0, 0.3]
    terminated, reward, info = False, 0.0, {}
    for _ in range(300):
        rel = w.pad.pos[0] - w.pos[0]
        action = np.clip(np.array([rel[0], rel[1], -0.5]) * [10, 10, 1], -1, 1)
        _, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    assert terminated and info["is_success"] and info["status"] == "SUCCESS"
    assert reward == env.cfg.reward.success_bonus
    assert info["touchdown_offset_m"] < 0.05


def test_vecenv_resets_finished_episodes_with_terminal_observation():
    cfg = EnvConfig(episode_s=1.0, pad=PadConfig(motions=["linear"]))
    env = TornadoVecEnv(cfg, n_envs=8, seed=0)
    obs = env.reset()
    assert obs.shape == (8, 15) and obs.dtype == np.float32
    finished = 0
    for _ in range(cfg.max_policy_steps + 1):
        obs, rewards, dones, infos = env.step(np.zeros((8, 3), dtype=np.float32))
        assert np.all(np.abs(obs) <= 1) and rewards.shape == (8,)
        for i in np.flatnonzero(dones):
            finished += 1
            assert infos[i]["terminal_observation"].shape == (15,)
            assert "TimeLimit.truncated" in infos[i]
            assert env.world.step_k[i] == 0 and env.world.status[i] == Status.FLYING
    assert finished >= 8


def test_sb3_td3_trains_on_the_vecenv():
    env = TornadoVecEnv(EnvConfig(), n_envs=4, seed=0)
    model = TD3("MlpPolicy", env, learning_starts=50, train_freq=1, gradient_steps=1,
                policy_kwargs={"net_arch": [32, 32]}, seed=0, device="cpu")  # fmt: skip
    model.learn(300)
    assert model.num_timesteps >= 300


@pytest.mark.parametrize("n", [1, 3])
def test_vecenv_seed_reproducible(n):
    a, b = TornadoVecEnv(EnvConfig(), n, seed=0), TornadoVecEnv(EnvConfig(), n, seed=0)
    a.seed(11)
    b.seed(11)
    np.testing.assert_array_equal(a.reset(), b.reset())
