"""A stable-baselines3 ``VecEnv`` over one batched World (no subprocesses, no copies per env)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from tornadodrone.env.action import env_action_target, env_turn_memory
from tornadodrone.env.landing_env import episode_info
from tornadodrone.env.observation import OBS_DIM, measure, normalise
from tornadodrone.env.reward import landing_reward, pad_distance
from tornadodrone.env.world import World
from tornadodrone.profiles import EnvConfig, StartConfig


class TornadoVecEnv(VecEnv):
    """``n_envs`` landing episodes stepped as one World; finished episodes reset in place.

    Follows SB3's VecEnv contract: ``step_wait`` returns the first observation of the new
    episode for finished envs, with the last one in ``info["terminal_observation"]`` and
    ``info["TimeLimit.truncated"]`` set on time-outs.
    """

    def __init__(self, cfg: EnvConfig, n_envs: int, seed: int = 0) -> None:
        self.cfg = cfg
        self.world = World(cfg, n=n_envs, seed=seed)
        self.render_mode = None
        super().__init__(
            n_envs,
            gym.spaces.Box(-1.0, 1.0, (OBS_DIM,), np.float32),
            gym.spaces.Box(-1.0, 1.0, (3,), np.float32),
        )
        self._actions = np.zeros((n_envs, 3))
        self._prev_d = np.zeros(n_envs)
        self._turns = env_turn_memory(cfg)  # the turn gate's memory, if the action contract has one

    def set_start(self, start: StartConfig) -> None:
        """Episodes reset from now on start from ``start`` (a training curriculum's)."""
        if start != self.world.cfg.start:
            self.world.cfg = self.world.cfg.model_copy(update={"start": start})

    def _obs(self) -> np.ndarray:
        self._meas = measure(self.world, self.cfg.realism)
        return normalise(self._meas.raw_obs, self.cfg.observation)

    def reset(self) -> np.ndarray:
        seeds = [s for s in self._seeds if s is not None]
        if len(seeds) == self.num_envs:
            self.world.reset(seeds=np.array(seeds, dtype=np.uint64))
        else:
            if seeds:
                self.world._seed_rng = np.random.default_rng(seeds[0])
            self.world.reset()
        self._reset_seeds()
        self._prev_d = pad_distance(self.world)
        self.reset_infos = [{} for _ in range(self.num_envs)]
        obs = self._obs()
        if self._turns is not None:
            self._turns.reset(np.ones(self.num_envs, bool), self._meas.raw_obs)
        return obs

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        if seed is not None:
            self.world._seed_rng = np.random.default_rng(seed)
        return [seed] * self.num_envs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, 3)  # action_target clips

    def step_wait(self):
        w = self.world
        turn = None if self._turns is None else self._turns.update(self._meas.raw_obs)
        w.step(env_action_target(self._meas.drone_pos, self._actions, self._meas.raw_obs, self.cfg, turn))
        rewards = landing_reward(w, self._prev_d, self.cfg.reward, self._actions)
        terminated = w.done.copy()
        truncated = (w.step_k >= self.cfg.max_policy_steps) & ~terminated
        dones = terminated | truncated
        obs = self._obs()
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if dones.any():
            for i in np.flatnonzero(dones):
                infos[i] = episode_info(w, i)
                infos[i]["terminal_observation"] = obs[i]
                infos[i]["TimeLimit.truncated"] = bool(truncated[i])
            w.reset(mask=dones)
            obs = self._obs()
            if self._turns is not None:
                self._turns.reset(dones, self._meas.raw_obs)
        self._prev_d = pad_distance(w)
        return obs, rewards, dones, infos

    def close(self) -> None:
        pass

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *args, indices: VecEnvIndices = None, **kwargs) -> list[Any]:
        return [getattr(self, method_name)(*args, **kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._indices(indices)]
