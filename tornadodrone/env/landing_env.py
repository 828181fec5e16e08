"""``TornadoLanding-v0``: one Crazyflie landing on a moving pad, as a gymnasium Env.

A thin view over a :class:`~tornadodrone.env.world.World` with ``n = 1``; the spaces, reward,
start state, episode end and rendering are tabled in :class:`TornadoLandingEnv`'s docstring.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from tornadodrone.env.action import env_action_target, env_turn_memory
from tornadodrone.env.observation import OBS_DIM, measure, normalise
from tornadodrone.env.render import SceneFrame, SceneRenderer, quat_to_rot
from tornadodrone.env.reward import landing_reward, pad_distance
from tornadodrone.env.world import Crash, Status, World
from tornadodrone.profiles import EnvConfig


def episode_info(world: World, i: int) -> dict[str, Any]:
    """What an episode's end reports for drone ``i``."""
    return {
        "status": Status(int(world.status[i])).name,
        "crash": Crash(int(world.crash_code[i])).name,
        "is_success": bool(world.status[i] == Status.SUCCESS),
        "touchdown_offset_m": float(world.td_offset[i]),
        "touchdown_speed_mps": float(np.linalg.norm(world.td_rel_vel[i])),
        "touchdown_tilt_rad": float(world.td_tilt[i]),
        "time_s": float(world.t_s[i]),
    }


class TornadoLandingEnv(gym.Env):
    """Land a Crazyflie on a moving, windy pad: one World with ``n = 1`` as a gymnasium Env.

    ``gym.make("TornadoLanding-v0", scenario="lmpl")`` builds it for a paper scenario (realism
    on) with the bundled agent's action scale; ``cfg=EnvConfig(...)`` gives any world.

    ## Action space: ``Box(-1, 1, (3,), float32)``

    | index | name | min | max | unit |
    |---|---|---|---|---|
    | 0 | x offset of the PID target from its base point | -1 | 1 | ``action_scale_m`` m |
    | 1 | y offset | -1 | 1 | ``action_scale_m`` m |
    | 2 | z offset | -1 | 1 | ``action_scale_m`` m |

    The base point is the measured drone position (``action_mode: offset``, the paper's) or the
    guidance law's target from the observed pad (``residual``); the target ``base +
    action_scale_m * action`` [m, world] (:func:`~tornadodrone.env.action.action_target`) is held
    for one policy step
    (``physics_hz / policy_hz`` physics steps, 8 at 240/30 Hz).

    ## Observation space: ``Box(-1, 1, (15,), float32)``

    | index | name | clipped to +- (then divided by) | unit |
    |---|---|---|---|
    | 0-2 | roll, pitch, yaw | ``angle_rad`` (pi) | rad |
    | 3-5 | drone velocity vx, vy, vz [world] | ``velocity_xy_mps`` (3), ``velocity_z_mps`` (2) | m/s |
    | 6-8 | angular velocity [body] | ``angular_velocity_rad_s`` (10) | rad/s |
    | 9-11 | pad top centre minus drone position [world] | ``rel_position_xy_m`` (3), ``rel_position_z_m`` (2) | m |
    | 12-14 | pad minus drone velocity [world] | ``rel_velocity_xy_mps`` (3), ``rel_velocity_z_mps`` (2) | m/s |

    With realism on, positions carry mocap noise and every quantity is read ``latency_s`` late.

    ## Reward
    The potential-field reward of :func:`tornadodrone.env.reward.landing_reward` (paper eq. 6-8):
    in ``tanh(...)`` per step, plus ``success_bonus`` on a landing and ``crash_penalty`` on a crash.

    ## Starting state
    Level and still, ``start.height_above_pad_m`` [m] above the pad top and ``start.radius_m`` [m]
    from its centre; the pad's motion family and parameters are drawn from the episode seed.

    ## Episode end
    Terminated on success (touchdown within ``landing.max_speed_mps`` and ``max_tilt_deg``, then
    ``landing.dwell_s`` [s] on the pad) or a crash (tilt, floor, pad side, arena, hard landing,
    sliding off); truncated after ``episode_s`` [s]. ``info`` then carries ``status``, ``crash``,
    ``is_success`` and the touchdown record (offset [m], speed [m/s], tilt [rad], time [s]).

    ## Rendering
    ``render_mode="rgb_array"``: ``render()`` returns a (480, 480, 3) uint8 3-D view (drone,
    pad, impeller and wind arrows, time), drawn offscreen with matplotlib. ``"human"``: the same
    image in a matplotlib window, refreshed every step (needs an interactive backend).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}

    def __init__(self, cfg: EnvConfig | None = None, render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}: use one of {self.metadata['render_modes']} or None")
        self.cfg = cfg or EnvConfig()
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": self.cfg.policy_hz}
        self.world = World(self.cfg, n=1)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (OBS_DIM,), np.float32)
        self._prev_d = np.zeros(1)
        self._turns = env_turn_memory(self.cfg)  # the turn gate's memory, if the action contract has one
        self._renderer = None
        self._window = None
        self._trail: list[np.ndarray] = []

    def _obs(self) -> np.ndarray:
        self._meas = measure(self.world, self.cfg.realism)
        return normalise(self._meas.raw_obs, self.cfg.observation)[0]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        episode_seed = self.np_random.integers(0, 2**63, size=1, dtype=np.uint64)
        self.world.reset(seeds=episode_seed)
        self._prev_d = pad_distance(self.world)
        self._trail = [self.world.pos[0].copy()]
        obs = self._obs()
        if self._turns is not None:
            self._turns.reset(np.ones(1, bool), self._meas.raw_obs)
        if self.render_mode == "human":
            self.render()
        return obs, {"episode_seed": int(episode_seed[0])}

    def step(self, action):
        w = self.world
        a = np.asarray(action, dtype=np.float64).reshape(1, 3)
        turn = None if self._turns is None else self._turns.update(self._meas.raw_obs)
        w.step(env_action_target(self._meas.drone_pos, a, self._meas.raw_obs, self.cfg, turn))  # from the measurement
        reward = float(landing_reward(w, self._prev_d, self.cfg.reward, a)[0])
        self._prev_d = pad_distance(w)
        terminated = bool(w.done[0])
        truncated = bool(w.step_k[0] >= self.cfg.max_policy_steps) and not terminated
        info = episode_info(w, 0) if terminated or truncated else {}
        self._trail.append(w.pos[0].copy())
        obs = self._obs()
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    def scene(self) -> SceneFrame:
        """The current moment as a :class:`~tornadodrone.env.render.SceneFrame`."""
        w = self.world
        rot = w.pad.rot[0]
        return SceneFrame(
            t_s=float(w.t_s[0]), drone_pos=w.pos[0].copy(), pad_pos=w.pad.pos[0].copy(),
            pad_size_m=self.cfg.pad.size_m, wind_force_n=w.wind_force[0].copy(), trail=np.array(self._trail),
            drone_rot=quat_to_rot(w.quat[0]), nozzle_pos=w.pad.pos[0] + rot @ w.jet_origin[0],
            jet_dir=rot @ w.jet_dir[0], impeller_rpm=float(w.jet_rpm[0]), target_pos=w.target[0].copy(),
        )  # fmt: skip

    def render(self) -> np.ndarray | None:
        """``rgb_array``: the frame (480, 480, 3) uint8; ``human``: show it in a window, return None."""
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: pass render_mode='rgb_array' or 'human' to make()")
            return None
        if self._renderer is None:
            xy = self.cfg.pad.region_radius_m + 0.5  # the pad turns back at region_radius_m
            z = self.cfg.pad.top_height_m + self.cfg.start.height_above_pad_m[1] + 0.3
            self._renderer = SceneRenderer(np.array([[-xy, xy], [-xy, xy], [0.0, z]]))
        image = self._renderer.rgb(self.scene())
        if self.render_mode == "rgb_array":
            return image
        self._show(image)
        return None

    def _show(self, image: np.ndarray) -> None:
        import matplotlib.pyplot as plt

        if self._window is None:
            if not plt.get_backend().lower().startswith(("qt", "tk", "gtk", "wx", "macosx", "nbagg", "webagg")):
                gym.logger.warn(f"render_mode='human': matplotlib backend {plt.get_backend()} cannot open a window")
            plt.ion()
            fig, ax = plt.subplots(figsize=(6, 6))
            ax.set_axis_off()
            self._window = (fig, ax.imshow(image))
        else:
            self._window[1].set_data(image)
        self._window[0].canvas.draw_idle()
        plt.pause(1.0 / self.metadata["render_fps"])

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window[0])
            self._window = None
