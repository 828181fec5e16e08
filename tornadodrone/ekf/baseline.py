"""EKF + PID baseline (paper section III.D).

Per drone, a filterpy ``KalmanFilter`` with the paper's constant-velocity model (state
``[x, y, z, vx, vy, vz]``, ``A`` with the real policy period ``dt``, ``H`` picking position)
tracks the pad from noisy mocap. The same onboard PID the agent drives then flies the drone,
steered by the guidance law :func:`tornadodrone.env.action.guidance_target` on the filtered
pad: over the pad's predicted position (``lookahead_s`` ahead) at ``approach_height_m``; once
the horizontal error is under ``descend_radius_m`` it descends, and below ``final_height_m`` it
pushes down onto the pad (aiming ``final_push_m`` under its top); with ``settle_speed_mps`` set,
a drone swinging over a still pad first settles (:func:`tornadodrone.env.action.settle_hold`);
with ``feedback_gain`` or ``feedback_damping_s`` set, the target also leans against the drone's
offset from the pad and its relative velocity (:func:`tornadodrone.env.action.feedback_step`).
Targets are kept within ``max_step_m`` of the drone (plus ``max_step_speed_s`` per m/s of pad
speed, so a fast pad can be led) so the PID never tilts past its sane range. (A ``residual``
agent adds its action to the same law.) The model is linear, so the "EKF" is the plain Kalman filter.
"""

from __future__ import annotations

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter

from tornadodrone.env.action import feedback_step, guidance_target, settle_hold
from tornadodrone.env.observation import Measurement
from tornadodrone.profiles import BaselineConfig


def make_pad_filter(dt_s: float, cfg: BaselineConfig, pad_pos: np.ndarray) -> KalmanFilter:
    """A constant-velocity Kalman filter on one pad, initialised at ``pad_pos`` (3,), at rest."""
    kf = KalmanFilter(dim_x=6, dim_z=3)
    kf.F = np.eye(6)
    kf.F[:3, 3:] = dt_s * np.eye(3)
    kf.H = np.eye(3, 6)
    kf.R = cfg.meas_noise_m**2 * np.eye(3)
    kf.Q = Q_discrete_white_noise(dim=2, dt=dt_s, var=cfg.accel_noise_mps2**2, block_size=3, order_by_dim=False)
    kf.x = np.concatenate([pad_pos, np.zeros(3)])
    kf.P = np.diag([cfg.meas_noise_m**2] * 3 + [0.5**2] * 3)
    return kf


class EkfPidBaseline:
    """Batch controller: ``targets(measurement) -> (n, 3)`` PID target positions [m, world]."""

    name = "ekf-pid"

    def __init__(self, n: int, dt_s: float, cfg: BaselineConfig) -> None:
        self.n, self.dt_s, self.cfg = n, dt_s, cfg
        self.filters: list[KalmanFilter | None] = [None] * n
        self.pad_estimate = np.zeros((n, 6))  # (n, 6) [m, m/s] filtered pad state

    def reset(self, mask: np.ndarray, m: Measurement) -> None:
        for i in np.flatnonzero(mask):
            self.filters[i] = make_pad_filter(self.dt_s, self.cfg, m.pad_pos[i])
            self.pad_estimate[i] = self.filters[i].x

    def describe(self) -> dict:
        """What this controller flies with (the run folder records it)."""
        return {"name": self.name, "baseline": self.cfg.model_dump(mode="json")}

    def targets(self, m: Measurement, active: np.ndarray | None = None) -> np.ndarray:
        """PID targets for every drone; filters of inactive (finished) drones are left alone."""
        cfg = self.cfg
        idx = range(self.n) if active is None else np.flatnonzero(active)
        for i in idx:
            kf = self.filters[i]
            kf.predict()
            kf.update(m.pad_pos[i])
            self.pad_estimate[i] = kf.x
        pad_pos, pad_vel = self.pad_estimate[:, :3], self.pad_estimate[:, 3:]
        target = guidance_target(m.drone_pos, pad_pos, pad_vel, cfg)
        target = target + feedback_step(m.drone_pos, m.drone_vel, pad_pos, pad_vel, cfg)
        return settle_hold(target, m.drone_pos, m.drone_vel, pad_pos, pad_vel, cfg)
