"""The potential-field landing reward (paper eq. 6-8), batched.

The paper gives the shape, not the values; ours are in ``RewardConfig`` (and so in every
training profile). With ``d`` the distance from the drone to the pad-top centre:

* ``d > far_m``: ``tanh(gamma)`` (far-away penalty);
* otherwise ``tanh(alpha * (d_prev - d) - U - beta * unsafe + Delta)`` where
  ``U = 1/2 zeta d^2 + U_rep`` (attractive plus repulsive potential),
  ``U_rep = 1/2 eta (1/sigma - 1/Q)^2`` for obstacle clearance ``sigma < Q`` (the floor, and the
  pad's side while below its top), ``unsafe`` flags a drone below the pad top or within
  ``edge_margin_m`` of its edge close above it, and ``Delta = -speed_k * max(0, |v_rel| -
  speed_allow - d)`` penalises drone-vs-pad speed beyond an allowance that grows with distance;
  ``time_penalty`` (ours) makes hovering above the pad cost something, so landing pays; with
  ``time_penalty_full_mps`` it scales with the pad's horizontal speed, full from that speed on, so
  over a still pad only precision pays and over a moving one landing soon does too;
  ``centring_k * lateral`` (ours) makes being off-centre cost something while within
  ``centring_height_m`` above the pad top, so the drone centres before touchdown, not at it;
  ``action_k * |clip(action)|^2`` (ours) makes acting cost something, so a residual that does not
  help its guidance law stays at 0.
  We read the paper's ``alpha (d_target - R)`` as progress between steps.
* terminal steps: ``success_bonus * (1 - precision_weight * miss)`` on a landing, with
  ``miss = min(1, offset / scale)`` (``precision_shape: linear``) or ``1 - exp(-offset / scale)``
  (``exp``) and ``scale`` = ``precision_scale_m``, unset half the pad side (ours: the paper
  scores precision, so the reward does too); ``crash_penalty`` on a crash.
"""

from __future__ import annotations

import numpy as np

from tornadodrone.env.world import Status, World
from tornadodrone.profiles import RewardConfig


def pad_distance(world: World) -> np.ndarray:
    """Distance [m] from each drone to its pad-top centre: (n,)."""
    return np.linalg.norm(world.pad.pos - world.pos, axis=1)


def landing_reward(world: World, prev_distance: np.ndarray, cfg: RewardConfig,
                   action: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """Reward of the step just taken: (n,) float32; ``action`` (n, 3), the step's, for ``action_k``."""
    rel = world.pos - world.pad.pos
    d = np.linalg.norm(rel, axis=1)
    half = world.cfg.pad.size_m / 2
    lateral = np.max(np.abs(rel[:, :2]), axis=1)  # Chebyshev distance: the pad top is a square
    below_top = rel[:, 2] < 0
    side_gap = np.where(below_top, np.maximum(lateral - half, 1e-3), np.inf)
    sigma = np.maximum(np.minimum(world.pos[:, 2], side_gap), 1e-3)
    u_rep = np.where(sigma < cfg.q_max_m, 0.5 * cfg.eta * (1 / sigma - 1 / cfg.q_max_m) ** 2, 0.0)
    u_att = 0.5 * cfg.zeta * d**2
    near_edge = (lateral > half - cfg.edge_margin_m) & (rel[:, 2] < 0.15)
    unsafe = below_top | near_edge
    v_rel = np.linalg.norm(world.vel - world.pad.vel, axis=1)
    delta = -cfg.speed_k * np.maximum(0.0, v_rel - cfg.speed_allow_mps - d)
    time_cost = cfg.time_penalty
    if cfg.time_penalty_full_mps:
        pad_speed_mps = np.linalg.norm(world.pad.vel[:, :2], axis=1)
        time_cost = cfg.time_penalty * np.minimum(1.0, pad_speed_mps / cfg.time_penalty_full_mps)
    shaped = cfg.alpha * (prev_distance - d) - u_att - u_rep - cfg.beta * unsafe + delta - time_cost
    if cfg.centring_k:
        close_above = (rel[:, 2] >= 0) & (rel[:, 2] < cfg.centring_height_m)
        shaped = shaped - cfg.centring_k * np.where(close_above, np.linalg.norm(rel[:, :2], axis=1), 0.0)
    if cfg.action_k and action is not None:
        shaped = shaped - cfg.action_k * np.sum(np.clip(action, -1.0, 1.0) ** 2, axis=1)
    r = np.where(d > cfg.far_m, np.tanh(cfg.gamma), np.tanh(shaped))
    scale = cfg.precision_scale_m or half
    if cfg.precision_shape == "exp":  # steepest at the centre, and still a slope for the moving pads' 3-4 cm
        miss = 1.0 - np.exp(-world.td_offset / scale)
    else:  # touchdown offset as a fraction of the precision scale
        miss = np.minimum(1.0, world.td_offset / scale)
    r = np.where(world.status == Status.SUCCESS, cfg.success_bonus * (1 - cfg.precision_weight * miss), r)
    r = np.where(world.status == Status.CRASHED, cfg.crash_penalty, r)
    return r.astype(np.float32)
