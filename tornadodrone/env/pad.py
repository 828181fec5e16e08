"""Landing-pad motion: static, linear with sudden turns, curved with shifts, complex 3-D.

A linear pad may first run straight away from the drone's start (``linear_away_s``, the chase
scenarios; in a ``linear_away_prob`` share of its episodes) before its turns begin, and a
change of direction may instead be an abrupt stop, the pad at rest until its next change
(``stop_prob``, the LMPL-STOP scenario; never two stops in a row).

The pad's velocity (and tilt) is set once per policy step by :func:`update_pad` and held while
the physics kernel integrates its position, so a pad path is piecewise linear at the policy
rate. Every parameter is drawn per episode from the counter-based generator in
:mod:`tornadodrone.env.rng`, so no policy can learn one fixed path, and every velocity
component stays within ``max_axis_speed_mps``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tornadodrone.env import rng
from tornadodrone.profiles import PadConfig

MOTIONS = ("static", "linear", "curved", "complex")
STATIC, LINEAR, CURVED, COMPLEX = range(4)
_N_SINES = 2  # sinusoids per horizontal axis in complex motion


@dataclass
class PadState:
    """Batched pad state; every array has a leading drone axis ``n``."""

    n: int
    pos: np.ndarray = field(init=False)  # (n, 3) [m, world] centre of the top face
    vel: np.ndarray = field(init=False)  # (n, 3) [m/s, world]
    rot: np.ndarray = field(init=False)  # (n, 3, 3) pad -> world; column 2 is the top normal
    motion: np.ndarray = field(init=False)  # (n,) motion family index
    speed: np.ndarray = field(init=False)  # (n,) [m/s] horizontal speed (linear, curved)
    heading: np.ndarray = field(init=False)  # (n,) [rad] direction of travel in xy
    turn_rate: np.ndarray = field(init=False)  # (n,) [rad/s] curved motion
    next_change_s: np.ndarray = field(init=False)  # (n,) [s] episode time of the next direction change
    changes: np.ndarray = field(init=False)  # (n,) direction changes so far (random counter)
    away_s: np.ndarray = field(init=False)  # (n,) [s] a linear pad runs straight away until this episode time
    stopped: np.ndarray = field(init=False)  # (n,) a linear pad at rest until its next change (stop_prob)
    sine_v: np.ndarray = field(init=False)  # (n, 3, 2) [m/s] complex: velocity amplitudes
    sine_w: np.ndarray = field(init=False)  # (n, 3, 2) [rad/s]
    sine_phase: np.ndarray = field(init=False)  # (n, 3, 2) [rad]
    tilt_amp: np.ndarray = field(init=False)  # (n, 2) [rad] roll, pitch amplitude
    tilt_w: np.ndarray = field(init=False)  # (n, 2) [rad/s]

    def __post_init__(self) -> None:
        n = self.n
        self.pos = np.zeros((n, 3))
        self.vel = np.zeros((n, 3))
        self.rot = np.tile(np.eye(3), (n, 1, 1))
        self.motion = np.zeros(n, dtype=np.int64)
        self.speed = np.zeros(n)
        self.heading = np.zeros(n)
        self.turn_rate = np.zeros(n)
        self.next_change_s = np.full(n, np.inf)
        self.changes = np.zeros(n, dtype=np.uint64)
        self.away_s = np.zeros(n)
        self.stopped = np.zeros(n, dtype=bool)
        self.sine_v = np.zeros((n, 3, _N_SINES))
        self.sine_w = np.ones((n, 3, _N_SINES))
        self.sine_phase = np.zeros((n, 3, _N_SINES))
        self.tilt_amp = np.zeros((n, 2))
        self.tilt_w = np.ones((n, 2))


def reset_pad(pad: PadState, idx: np.ndarray, seeds: np.ndarray, cfg: PadConfig) -> None:
    """Draw a new episode's pad for drones ``idx`` (their episode ``seeds``, same length)."""
    k = len(idx)
    if k == 0:
        return
    u = lambda stream, lo=0.0, hi=1.0: rng.uniform(seeds, 0, stream, lo, hi)  # noqa: E731
    codes = np.array([MOTIONS.index(m) for m in cfg.motions])
    pad.motion[idx] = codes[np.minimum((u(1) * len(codes)).astype(np.int64), len(codes) - 1)]
    r, phi = cfg.start_radius_m * np.sqrt(u(2)), u(3, 0.0, 2 * np.pi)
    pad.pos[idx] = np.stack([r * np.cos(phi), r * np.sin(phi), np.full(k, cfg.top_height_m)], axis=1)
    pad.vel[idx] = 0.0
    pad.rot[idx] = np.eye(3)
    pad.speed[idx] = u(4, *cfg.speed_mps)
    pad.heading[idx] = u(5, 0.0, 2 * np.pi)
    turn = np.radians(u(6, *cfg.turn_rate_deg_s))
    pad.turn_rate[idx] = np.where(u(7) < 0.5, -turn, turn)
    pad.next_change_s[idx] = u(8, *cfg.segment_s)
    pad.away_s[idx] = 0.0
    if cfg.linear_away_s > 0:
        runs = np.ones(k, dtype=bool) if cfg.linear_away_prob >= 1 else u(15) < cfg.linear_away_prob
        pad.away_s[idx] = np.where(runs, cfg.linear_away_s, 0.0)
        _run_away_from_start(pad, idx, seeds, cfg, runs)
    pad.changes[idx] = 0
    pad.stopped[idx] = False
    # Complex motion: per axis two sinusoids whose velocity amplitudes sum to a drawn speed.
    total = np.minimum(u(9, *cfg.speed_mps), cfg.max_axis_speed_mps)
    split = u(10, 0.3, 0.7)
    for axis in range(2):
        scale = u(11 + axis, 0.5, 1.0)
        pad.sine_v[idx, axis, 0] = total * scale * split
        pad.sine_v[idx, axis, 1] = total * scale * (1 - split)
    vz = np.minimum(u(13, *cfg.vertical_speed_mps), cfg.max_axis_speed_mps)
    pad.sine_v[idx, 2, 0] = vz
    pad.sine_v[idx, 2, 1] = 0.0
    for axis in range(3):
        for j in range(_N_SINES):
            pad.sine_w[idx, axis, j] = 2 * np.pi / u(20 + 2 * axis + j, *cfg.period_s)
            pad.sine_phase[idx, axis, j] = u(30 + 2 * axis + j, 0.0, 2 * np.pi)
    tilt = np.radians(cfg.tilt_max_deg)
    for axis in range(2):
        pad.tilt_amp[idx, axis] = u(40 + axis, 0.0, tilt)
        pad.tilt_w[idx, axis] = 2 * np.pi / u(42 + axis, *cfg.period_s)


def _run_away_from_start(pad: PadState, idx: np.ndarray, seeds: np.ndarray, cfg: PadConfig, runs: np.ndarray) -> None:
    """Linear pads of ``idx`` where ``runs`` head straight away from the drone's start for ``cfg.linear_away_s``.

    The drone starts at azimuth ``phi`` about the pad, drawn by :meth:`World.reset` from the
    same episode seed (stream 101), so away from it is ``phi + pi``. The speed is lowered where
    needed so that no velocity component exceeds ``max_axis_speed_mps`` and the later clip
    never bends the straight run.
    """
    lin = (pad.motion[idx] == LINEAR) & runs
    heading = rng.uniform(seeds, 0, 101, 0.0, 2 * np.pi) + np.pi
    axis_max = np.maximum(np.abs(np.cos(heading)), np.abs(np.sin(heading)))
    speed = np.minimum(pad.speed[idx], cfg.max_axis_speed_mps / axis_max)
    pad.heading[idx] = np.where(lin, heading, pad.heading[idx])
    pad.speed[idx] = np.where(lin, speed, pad.speed[idx])
    later = np.maximum(pad.next_change_s[idx], cfg.linear_away_s)
    pad.next_change_s[idx] = np.where(lin, later, pad.next_change_s[idx])


def _rotation_rp(roll: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) for roll about x then pitch about y (R = Ry @ Rx)."""
    cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    zero = np.zeros_like(roll)
    return np.stack(
        [
            np.stack([cp, sp * sr, sp * cr], -1),
            np.stack([zero, cr, -sr], -1),
            np.stack([-sp, cp * sr, cp * cr], -1),
        ],
        axis=1,
    )


def update_pad(pad: PadState, t_s: np.ndarray, dt_s: float, seeds: np.ndarray, cfg: PadConfig) -> None:
    """Set every pad's velocity and tilt for the policy step that starts at episode time ``t_s``."""
    m = pad.motion
    moving = (m == LINEAR) | (m == CURVED)
    xy = pad.pos[:, :2]
    r = np.linalg.norm(xy, axis=1)
    outward = np.einsum("ij,ij->i", xy, pad.vel[:, :2]) > 0
    running_away = (m == LINEAR) & (t_s < pad.away_s)  # no turn back before the run is over
    escaping = moving & (r > cfg.region_radius_m) & outward & ~running_away
    change = moving & ((t_s >= pad.next_change_s) | escaping)
    if change.any():
        idx = np.flatnonzero(change)
        s, c = seeds[idx], pad.changes[idx] + np.uint64(1)
        pad.changes[idx] = c
        home = np.arctan2(-xy[idx, 1], -xy[idx, 0])
        spread = rng.uniform(s, c, 50, -np.pi / 3, np.pi / 3)
        lin = m[idx] == LINEAR
        # Linear: turn back sharply (towards home when far out); curved: reverse the turn.
        back = np.where(r[idx] > 0.5 * cfg.region_radius_m, home, pad.heading[idx] + np.pi)
        pad.heading[idx] = np.where(lin | escaping[idx], back + spread, pad.heading[idx])
        pad.turn_rate[idx] = np.where(lin, pad.turn_rate[idx], -pad.turn_rate[idx])
        pad.next_change_s[idx] = t_s[idx] + rng.uniform(s, c, 51, *cfg.segment_s)
        if cfg.stop_prob > 0:  # an abrupt stop instead of a turn; the next change sets off on the new heading
            pad.stopped[idx] = lin & ~pad.stopped[idx] & (rng.uniform(s, c, 52, 0.0, 1.0) < cfg.stop_prob)
    pad.heading = np.where(m == CURVED, pad.heading + pad.turn_rate * dt_s, pad.heading)
    vel = np.zeros_like(pad.vel)
    going = moving & ~pad.stopped
    vel[:, 0] = np.where(going, pad.speed * np.cos(pad.heading), 0.0)
    vel[:, 1] = np.where(going, pad.speed * np.sin(pad.heading), 0.0)
    c = np.flatnonzero(m == COMPLEX)
    if len(c):
        # Velocity at the middle of the step, so position integrates the sinusoid without drift.
        tm = (t_s[c] + 0.5 * dt_s)[:, None, None]
        vel[c] = (pad.sine_v[c] * np.cos(pad.sine_w[c] * tm + pad.sine_phase[c])).sum(axis=2)
        tilted = c[pad.tilt_amp[c].any(axis=1)]
        if len(tilted):
            ang = pad.tilt_amp[tilted] * np.sin(pad.tilt_w[tilted] * (t_s[tilted] + dt_s)[:, None])
            pad.rot[tilted] = _rotation_rp(ang[:, 0], ang[:, 1])
    np.clip(vel, -cfg.max_axis_speed_mps, cfg.max_axis_speed_mps, out=pad.vel)
