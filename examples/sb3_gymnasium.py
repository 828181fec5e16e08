"""Train stable-baselines3 on the gymnasium environment: `python examples/sb3_gymnasium.py [--steps 20000]`.

``import tornadodrone`` registers ``TornadoLanding-v0``; ``scenario="spl"`` gives the SPL world
with the bundled agent's action contract (residual actions on its guidance law, so action 0
already lands). Any SB3 algorithm trains on it; this is SAC from zero on one env, then a few
evaluation episodes. For training at speed use ``tornado train``, which steps 32 envs as one
batched world (``TornadoVecEnv``).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
from stable_baselines3 import SAC

import tornadodrone  # noqa: F401  (registers TornadoLanding-v0)

if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--episodes", type=int, default=5)
    args = ap.parse_args()
    env = gym.make("TornadoLanding-v0", scenario="spl")
    model = SAC("MlpPolicy", env, learning_starts=min(1000, args.steps // 2), seed=0, device="cpu")
    model.learn(total_timesteps=args.steps)
    landed, offsets = 0, []
    for k in range(args.episodes):
        obs, info = env.reset(seed=100 + k)
        terminated = truncated = False
        while not (terminated or truncated):
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
        if info.get("is_success"):
            landed += 1
            offsets.append(100 * info["touchdown_offset_m"])
    mean = f"{np.mean(offsets):.2f} cm" if offsets else "-"
    print(f"after {args.steps} steps: landed {landed} of {args.episodes} episodes, mean offset {mean}")
