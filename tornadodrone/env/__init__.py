"""The simulated world and the landing task: batched numpy/numba World, gymnasium Env, SB3 VecEnv."""

from gymnasium.envs.registration import register

register(id="TornadoLanding-v0", entry_point="tornadodrone.env.landing_env:TornadoLandingEnv")
