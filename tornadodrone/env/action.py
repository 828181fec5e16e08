"""The agent's action contract, in one place: an action in [-1, 1]^3 moves the PID's target.

Two modes (``EnvConfig.action_mode``; an actor file records its own):

* ``offset`` (the paper's): ``target = position + action_scale_m * clip(action, -1, 1)``, the
  measured drone position [m, world] moved by at most ``action_scale_m`` per axis;
* ``residual``: ``target = guidance + f * action_scale_m * clip(action, -1, 1)``, where
  ``guidance`` is the baseline's guidance law (:func:`guidance_target`, plus its feedback term
  :func:`feedback_step` where set) applied to what the observation already holds: the measured
  pad position, the pad-velocity estimate and the drone's velocity, and
  ``f`` is 1 in z and ``residual_xy_gain`` in x and y, times the turn gate
  (:func:`residual_xy_turn_fraction`, off unless set), which keeps the horizontal residual off
  while the pad runs straight (over a still pad too). Action 0 flies the guidance law; the agent
  learns the correction. The law's settle rule (:func:`settle_hold`) applies last, to the sum,
  with the observation's drone velocity.

The target is held for one policy step. The training envs, evaluation and flight all map
actions through :func:`action_target`; with the turn gate on, each keeps a :class:`PadTurnMemory`
per batch and passes its ``update`` once per policy step.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from tornadodrone.profiles import EnvConfig, GuidanceConfig

# Rows of the observation's raw components (env.observation's table) the residual mode reads.
_VEL, _PAD_REL_POS, _PAD_REL_VEL = slice(3, 6), slice(9, 12), slice(12, 15)


class GuidanceConstants(Protocol):
    """What :func:`guidance_target` reads: ``GuidanceConfig`` and ``BaselineConfig`` both have it."""

    lookahead_s: float
    max_step_m: float
    max_step_speed_s: float
    max_step_speed_above_mps: float
    approach_height_m: float
    descend_radius_m: float
    descend_radius_speed_s: float
    descend_radius_speed_above_mps: float
    descend_lookahead_s: float | None
    descend_step_m: float
    final_height_m: float
    final_push_m: float
    settle_speed_mps: float | None
    settle_still_below_mps: float
    feedback_gain: float
    feedback_damping_s: float
    feedback_max_m: float


def guidance_target(drone_pos_m: np.ndarray, pad_pos_m: np.ndarray, pad_vel_mps: np.ndarray,
                    g: GuidanceConstants) -> np.ndarray:  # fmt: skip
    """The baseline's guidance law: where to put the PID target, given an estimate of the pad.

    Over the pad's predicted position (``lookahead_s`` ahead) at ``approach_height_m`` above it;
    within ``descend_radius_m + descend_radius_speed_s * max(0, |pad xy velocity| -
    descend_radius_speed_above_mps)`` horizontally of the pad ``descend_lookahead_s`` ahead
    (unset: of the aim point), ``descend_step_m`` below the drone, and below ``final_height_m``
    ``final_push_m`` under the pad top. The step from the drone is capped at ``max_step_m +
    max_step_speed_s * max(0, |pad xy velocity| - max_step_speed_above_mps)``. (A drone chasing
    the aim point trails it by about its PID's lag, v / 2 s on the firmware's: the speed term, or
    a descend lookahead shorter than ``lookahead_s``, lets a fast pad be landed on.)

    Args:
        drone_pos_m: (n, 3) [m, world] measured drone position.
        pad_pos_m: (n, 3) [m, world] estimated pad-top centre.
        pad_vel_mps: (n, 3) [m/s, world] estimated pad velocity.
        g: the law's constants.

    Returns:
        (n, 3) [m, world] target positions.
    """
    pad = pad_pos_m + g.lookahead_s * pad_vel_mps
    check_s = g.lookahead_s if g.descend_lookahead_s is None else g.descend_lookahead_s
    check = pad_pos_m[:, :2] + check_s * pad_vel_mps[:, :2]
    dist_xy = np.linalg.norm(check - drone_pos_m[:, :2], axis=1)
    height = drone_pos_m[:, 2] - pad_pos_m[:, 2]
    pad_z = pad_pos_m[:, 2]
    descend_z = np.where(height < g.final_height_m, pad_z - g.final_push_m, drone_pos_m[:, 2] - g.descend_step_m)
    pad_speed_mps = np.linalg.norm(pad_vel_mps[:, :2], axis=1)
    radius = _grown(g.descend_radius_m, g.descend_radius_speed_s, pad_speed_mps, g.descend_radius_speed_above_mps)
    z = np.where(dist_xy < radius, descend_z, pad_z + g.approach_height_m)
    target = np.column_stack([pad[:, :2], z])
    step = target - drone_pos_m
    norm = np.linalg.norm(step, axis=1, keepdims=True)
    cap = _grown(g.max_step_m, g.max_step_speed_s, pad_speed_mps, g.max_step_speed_above_mps)[:, None]
    return drone_pos_m + step * np.minimum(1.0, cap / np.maximum(norm, 1e-9))


def settle_hold(target_m: np.ndarray, drone_pos_m: np.ndarray, drone_vel_mps: np.ndarray, pad_pos_m: np.ndarray,
                pad_vel_mps: np.ndarray, g: GuidanceConstants) -> np.ndarray:  # fmt: skip
    """``target_m`` with its height kept at least the drone's where the law says settle first.

    Where ``g.settle_speed_mps`` is set, the pad's estimated horizontal speed is at most
    ``settle_still_below_mps``, the drone is ``final_height_m`` or more above the pad top and its
    horizontal speed relative to the pad exceeds ``settle_speed_mps``. So a drone crosses to a
    still pad at the height it started from and comes down once it is slow: it does not carry its
    approach's speed into the touchdown. (Held in the final push too, or over a moving pad, a gusty
    wind or a moving pad would keep it from ever landing. Held only down to ``approach_height_m``
    instead, so the drone still comes down to it while crossing, it lands a still pad farther off
    than without the rule: the baseline on SPL, 0.56 cm at 0.1 m/s against 0.38 cm without it.)

    Args:
        target_m: (n, 3) [m, world] targets from the law (and a residual on top of it).
        drone_pos_m, drone_vel_mps: (n, 3) [m, m/s, world] the drone's measured position and velocity.
        pad_pos_m, pad_vel_mps: (n, 3) [m, m/s, world] the pad-top estimate the law used.
        g: the law's constants.

    Returns:
        (n, 3) [m, world] targets; ``target_m`` itself when settling is off.
    """
    if g.settle_speed_mps is None:
        return target_m
    still = np.linalg.norm(pad_vel_mps[:, :2], axis=1) <= g.settle_still_below_mps
    above = drone_pos_m[:, 2] - pad_pos_m[:, 2] >= g.final_height_m
    swinging = np.linalg.norm(drone_vel_mps[:, :2] - pad_vel_mps[:, :2], axis=1) > g.settle_speed_mps
    hold = still & above & swinging
    out = target_m.copy()
    out[hold, 2] = np.maximum(out[hold, 2], drone_pos_m[hold, 2])
    return out


def feedback_step(drone_pos_m: np.ndarray, drone_vel_mps: np.ndarray, pad_pos_m: np.ndarray,
                  pad_vel_mps: np.ndarray, g: GuidanceConstants) -> np.ndarray:  # fmt: skip
    """The law's feedback term: (n, 3) [m] to add to its target, zero in z and zero when off.

    ``-(feedback_gain * offset + feedback_damping_s * relative velocity)`` in x and y, each axis
    clipped to ``feedback_max_m``, with the drone's horizontal offset from the pad and its
    velocity relative to it. The firmware's position PID holds its target softly against the
    force disturbance; this outer loop stiffens and damps it over the pad. The clip keeps the
    term a correction: unclipped, it costs the chases landings (docs/controllers.md).

    Args:
        drone_pos_m, drone_vel_mps: (n, 3) [m, m/s, world] the drone's measured position and velocity.
        pad_pos_m, pad_vel_mps: (n, 3) [m, m/s, world] the pad-top estimate the law uses.
        g: the law's constants.
    """
    step = np.zeros_like(drone_pos_m, dtype=float)
    if g.feedback_gain == 0 and g.feedback_damping_s == 0:
        return step
    push = g.feedback_gain * (drone_pos_m[:, :2] - pad_pos_m[:, :2])
    push = push + g.feedback_damping_s * (drone_vel_mps[:, :2] - pad_vel_mps[:, :2])
    push = np.where(np.isfinite(push), push, 0.0)  # a lost sample leaves the law's target as it is
    step[:, :2] = np.clip(-push, -g.feedback_max_m, g.feedback_max_m)
    return step


def _grown(base_m: float, per_speed_s: float, speed_mps: np.ndarray, floor_mps: float) -> np.ndarray:
    """(n,) [m]: ``base_m`` grown by ``per_speed_s`` times the part of ``speed_mps`` (n,) above ``floor_mps``."""
    return base_m + per_speed_s * np.maximum(0.0, speed_mps - floor_mps)


def pad_velocity(raw_obs: np.ndarray) -> np.ndarray:
    """(n, 3) [m/s, world] the pad-velocity estimate the observation's components (n, 15) hold."""
    raw2 = np.atleast_2d(raw_obs)
    return raw2[:, _PAD_REL_VEL] + raw2[:, _VEL]


class PadTurnMemory:
    """The turn gate's state: how much each pad's estimated horizontal velocity changed lately.

    Keeps the last ``window_steps`` policy steps' pad-velocity estimates of a batch. Whoever maps
    actions with the turn gate on keeps one per batch, calls :meth:`reset` where an episode starts
    and :meth:`update` once per policy step, before :func:`action_target`.
    """

    def __init__(self, window_steps: int) -> None:
        self.window_steps = max(1, int(window_steps))
        self._past_xy: np.ndarray | None = None  # (window_steps, n, 2) [m/s], newest first

    @classmethod
    def for_law(cls, guidance: GuidanceConfig, policy_hz: float) -> PadTurnMemory | None:
        """The memory ``guidance``'s turn gate needs at ``policy_hz``; None when the gate is off."""
        if guidance.residual_xy_turn_window_s <= 0:
            return None
        return cls(round(guidance.residual_xy_turn_window_s * policy_hz))

    def reset(self, mask: np.ndarray, raw_obs: np.ndarray) -> None:
        """Forget the past of the rows in ``mask`` (n,): their pad has not turned yet."""
        now = pad_velocity(raw_obs)[:, :2]
        if self._past_xy is None or self._past_xy.shape[1] != len(now):
            self._past_xy = np.repeat(now[None], self.window_steps, axis=0)
        self._past_xy[:, mask] = now[mask][None]

    def update(self, raw_obs: np.ndarray) -> np.ndarray:
        """(n,) [m/s] the largest change of the pad's horizontal velocity estimate from any of the
        last ``window_steps`` steps to now; then remember now. A batch it has not seen starts still;
        a non-finite estimate (a lost mocap sample) counts as no change, then and while remembered."""
        now = pad_velocity(raw_obs)[:, :2]
        if self._past_xy is None or self._past_xy.shape[1] != len(now):
            self.reset(np.ones(len(now), bool), raw_obs)
        assert self._past_xy is not None
        change = np.linalg.norm(self._past_xy - now[None], axis=2)
        change_mps = np.where(np.isfinite(change), change, 0.0).max(axis=0)  # a lost sample is no turn
        self._past_xy = np.roll(self._past_xy, 1, axis=0)
        self._past_xy[0] = now
        return change_mps


def action_target(
    pos_m: np.ndarray,
    action: np.ndarray,
    action_scale_m: float,
    mode: str = "offset",
    raw_obs: np.ndarray | None = None,
    guidance: GuidanceConfig | None = None,
    pad_turn_mps: np.ndarray | None = None,
) -> np.ndarray:
    """PID target positions for ``action``.

    Args:
        pos_m: (n, 3) or (3,) [m, world] measured drone position.
        action: same shape, the agent's action; clipped to [-1, 1] (its dtype is kept, so a
            float32 action is scaled in float32 as the actor produced it).
        action_scale_m: [m] the largest target offset per axis.
        mode: ``offset`` or ``residual`` (module docstring).
        raw_obs: (n, 15) or (15,) the observation's components in SI units; ``residual`` only.
        guidance: the guidance law's constants; ``residual`` only.
        pad_turn_mps: (n,) [m/s] :meth:`PadTurnMemory.update` of this step; ``residual`` with the
            turn gate on only.

    Returns:
        (n, 3) or (3,) [m, world] target positions.
    """
    offset = action_scale_m * np.clip(action, -1.0, 1.0)
    if mode == "offset":
        return pos_m + offset
    if mode != "residual":
        raise ValueError(f"action mode {mode!r}: expected offset or residual")
    if raw_obs is None or guidance is None:
        raise ValueError("the residual action mode needs the raw observation and the guidance constants")
    pos2, raw2 = np.atleast_2d(pos_m), np.atleast_2d(raw_obs)
    pad_pos = pos2 + raw2[:, _PAD_REL_POS]
    pad_vel = pad_velocity(raw2)
    base = guidance_target(pos2, pad_pos, pad_vel, guidance) + feedback_step(pos2, raw2[:, _VEL], pad_pos, pad_vel,
                                                                             guidance)  # fmt: skip
    fraction = np.ones_like(base)
    fraction[:, :2] = guidance.residual_xy_gain
    if guidance.residual_xy_turn_window_s > 0:
        if pad_turn_mps is None:
            raise ValueError("the turn gate needs the pad's velocity change (a PadTurnMemory's update)")
        fraction[:, :2] *= residual_xy_turn_fraction(np.reshape(pad_turn_mps, -1), guidance)[:, None]
    target = settle_hold(base + fraction * np.atleast_2d(offset), pos2, raw2[:, _VEL], pad_pos, pad_vel, guidance)
    return target.reshape(np.shape(pos_m))


def residual_xy_turn_fraction(pad_turn_mps: np.ndarray, guidance: GuidanceConfig) -> np.ndarray:
    """Turn gate (n,) in [0, 1] on the x and y residual, from each pad's velocity change (n,) [m/s].

    0 at or below ``residual_xy_turn_still_mps``, 1 from ``residual_xy_turn_full_mps`` on, linear
    between; 1 everywhere with the gate off (``residual_xy_turn_window_s`` 0). Why: the law's
    lookahead is exact for a pad at constant velocity, so on a straight run the residual only adds
    spread; it earns its keep after a turn. Measured on the bundled network (100 episodes, seed
    2000, a 1 s window, 0.1-0.2 m/s): CHASE 1.33 -> 0.89 cm, LMPL 1.36 -> 1.39 cm; with no x and
    y residual at all LMPL lands 1.70 cm.
    """
    if guidance.residual_xy_turn_window_s <= 0:
        return np.ones_like(pad_turn_mps, dtype=float)
    return _ramp(pad_turn_mps, guidance.residual_xy_turn_still_mps, guidance.residual_xy_turn_full_mps)


def _ramp(value: np.ndarray, still: float, full: float) -> np.ndarray:
    """(n,) in [0, 1]: 0 at or below ``still``, 1 from ``full`` on, linear between (a step if they are equal)."""
    if full == still:
        return (value > still).astype(float)
    return np.clip((value - still) / (full - still), 0.0, 1.0)


def env_action_target(pos_m: np.ndarray, action: np.ndarray, raw_obs: np.ndarray, env: EnvConfig,
                      pad_turn_mps: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """:func:`action_target` with the action contract of ``env`` (its scale, mode and guidance)."""
    return action_target(pos_m, action, env.action_scale_m, env.action_mode, raw_obs, env.guidance, pad_turn_mps)


def env_turn_memory(env: EnvConfig) -> PadTurnMemory | None:
    """The :class:`PadTurnMemory` ``env``'s action contract needs; None without the turn gate."""
    if env.action_mode != "residual":
        return None
    return PadTurnMemory.for_law(env.guidance, env.policy_hz)
