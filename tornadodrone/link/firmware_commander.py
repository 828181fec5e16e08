"""Decoding of the Crazyflie's setpoint packets and the high-level commander's plans, as pure functions.

What each setpoint does in the emulator (the world's controller flies position targets, so
every mode is mapped onto a position target ``[m, world]`` and a yaw target ``[rad]``):

| setpoint (cflib call) | packet (firmware decoder) | emulator |
|---|---|---|
| ``send_stop_setpoint`` | generic type 0 | motors off at once |
| ``send_setpoint(r, p, yawrate, thrust)`` | port 3 rpyt (crtp_commander_rpyt.c) | see below |
| ``send_velocity_world_setpoint`` | type 8 (legacy 1) | velocity command in the world frame; yaw rate integrated |
| ``send_zdistance_setpoint`` | type 9 (legacy 2) | absolute height; roll/pitch as in rpyt |
| ``send_hover_setpoint`` | type 10 (legacy 5) | body-frame velocity rotated by yaw; absolute height |
| ``send_position_setpoint`` | type 7 | position and absolute yaw |
| ``send_full_state_setpoint`` | type 6 (mm, mm/s, compressed quaternion) | position and the quaternion's yaw |
| ``send_manual_control`` | type 11 | as rpyt |

Attitude setpoints (rpyt, zdistance, manual) are approximate: thrust 0 stops the motors; else
the tilt gives a horizontal acceleration ``g tan(angle)`` and thrust / ``posCtlPid.thrustBase``
a vertical one, integrated (with light damping) into a velocity command.

The yaw rate's sign follows the packet type. The legacy velocity, zdistance and hover types
(1, 2, 5) and rpyt carry it negated, and the firmware negates it back; types 8, 9 and 10 carry
it as it is, positive counter-clockwise (crazyflie-firmware PR #1456 and cflib PR #516, 2025:
cflib sends them to protocol version 9 and later, the legacy ones with ``-yawrate`` before).
So ``MotionCommander.turn_left`` turns left on either protocol. A setpoint with a non-finite
number raises :class:`NonFinite`; a short one raises ``struct.error``.
"""

from __future__ import annotations

import math
import struct
from typing import NamedTuple

import numpy as np

from tornadodrone.link import crtp

GRAVITY_MPS2 = 9.81


class NonFinite(ValueError):
    """A setpoint or command carrying NaN or infinity."""


class Setpoint(NamedTuple):
    """A decoded setpoint. ``kind``: stop | position | velocity | attitude.

    pos_m: (3,) position target [m, world] (position); vel_mps: (3,) velocity command [m/s, world]
    (velocity); acc_mps2: (3,) acceleration command [m/s^2, world-aligned, yaw frame] (attitude);
    z_m: absolute height overriding the z of vel/acc; yaw_rad absolute yaw; yawrate_rad_s.
    body_frame: vel/acc are in the yaw-aligned body frame and must be rotated by the yaw.
    """

    kind: str
    pos_m: tuple[float, float, float] | None = None
    vel_mps: tuple[float, float, float] | None = None
    acc_mps2: tuple[float, float, float] | None = None
    z_m: float | None = None
    yaw_rad: float | None = None
    yawrate_rad_s: float | None = None
    body_frame: bool = False


def _finite(*values: float) -> None:
    if not all(math.isfinite(v) for v in values):
        raise NonFinite("non-finite value in a setpoint")


def _tilt_acc(roll_deg: float, pitch_deg: float, az: float = 0.0) -> tuple[float, float, float]:
    """Acceleration [m/s^2, yaw frame] of a level-thrust drone tilted by roll and pitch (user signs)."""
    r, p = np.radians(np.clip([roll_deg, pitch_deg], -60, 60))
    return (GRAVITY_MPS2 * math.tan(p), -GRAVITY_MPS2 * math.tan(r), az)


def decode_rpyt(data: bytes, thrust_base: float) -> Setpoint:
    """Port 3 legacy setpoint ``<fffH`` roll, pitch (sent negated by cflib), yaw rate [deg/s], thrust."""
    roll, pitch_neg, yawrate, thrust = struct.unpack("<fffH", data[:14])
    _finite(roll, pitch_neg, yawrate)
    if thrust == 0:
        return Setpoint("stop")
    az = GRAVITY_MPS2 * (thrust / max(thrust_base, 1.0) - 1.0)
    return Setpoint("attitude", acc_mps2=_tilt_acc(roll, -pitch_neg, az), yawrate_rad_s=-math.radians(yawrate),
                    body_frame=True)  # fmt: skip


# Generic setpoint types whose yaw rate travels negated (the firmware's legacy decoders negate it back).
LEGACY_YAW_SIGN = (crtp.SETPOINT_VELOCITY_WORLD_LEGACY, crtp.SETPOINT_ZDISTANCE_LEGACY, crtp.SETPOINT_HOVER_LEGACY)


def decode_generic(data: bytes, thrust_base: float) -> Setpoint:
    """A generic-commander setpoint (port 7 channel 0): type byte then the type's fields."""
    kind, body = data[0], data[1:]
    if kind == crtp.SETPOINT_STOP:
        return Setpoint("stop")
    if kind == crtp.SETPOINT_POSITION:
        x, y, z, yaw_deg = struct.unpack("<4f", body[:16])
        _finite(x, y, z, yaw_deg)
        return Setpoint("position", pos_m=(x, y, z), yaw_rad=math.radians(yaw_deg))
    sign = -1.0 if kind in LEGACY_YAW_SIGN else 1.0  # the yaw rate's sign on the wire (module docstring)
    if kind in (crtp.SETPOINT_VELOCITY_WORLD, crtp.SETPOINT_VELOCITY_WORLD_LEGACY):
        vx, vy, vz, yawrate = struct.unpack("<4f", body[:16])
        _finite(vx, vy, vz, yawrate)
        return Setpoint("velocity", vel_mps=(vx, vy, vz), yawrate_rad_s=sign * math.radians(yawrate))
    if kind in (crtp.SETPOINT_HOVER, crtp.SETPOINT_HOVER_LEGACY):
        vx, vy, yawrate, z = struct.unpack("<4f", body[:16])
        _finite(vx, vy, yawrate, z)
        return Setpoint("velocity", vel_mps=(vx, vy, 0.0), z_m=z, yawrate_rad_s=sign * math.radians(yawrate),
                        body_frame=True)  # fmt: skip
    if kind in (crtp.SETPOINT_ZDISTANCE, crtp.SETPOINT_ZDISTANCE_LEGACY):
        roll, pitch, yawrate, z = struct.unpack("<4f", body[:16])
        _finite(roll, pitch, yawrate, z)
        return Setpoint("attitude", acc_mps2=_tilt_acc(roll, pitch), z_m=z, yawrate_rad_s=sign * math.radians(yawrate),
                        body_frame=True)  # fmt: skip
    if kind == crtp.SETPOINT_FULL_STATE:
        fields = struct.unpack("<9hI3h", body[:28])
        pos = tuple(v / 1000 for v in fields[0:3])
        qx, qy, qz, qw = decompress_quaternion(fields[9])
        yaw = math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
        return Setpoint("position", pos_m=pos, yaw_rad=yaw)
    if kind == crtp.SETPOINT_MANUAL:
        roll, pitch_neg, yawrate, thrust, _rate_mode = struct.unpack("<fffHB", body[:15])
        return decode_rpyt(struct.pack("<fffH", roll, pitch_neg, yawrate, thrust), thrust_base)
    raise ValueError(f"unknown setpoint type {kind}")


def decompress_quaternion(comp: int) -> tuple[float, float, float, float]:
    """[qx, qy, qz, qw] of the firmware's 32-bit 'smallest three' quaternion (quatcompress.h layout:
    2 bits index of the largest component, then 3 x (sign bit + 9-bit magnitude of <= 1/sqrt 2))."""
    largest = comp >> 30
    q = [0.0, 0.0, 0.0, 0.0]
    squares = 0.0
    for i in (3, 2, 1, 0):
        if i == largest:
            continue
        magnitude = (comp & 0x1FF) / 0x1FF * (1 / math.sqrt(2))
        q[i] = -magnitude if (comp >> 9) & 1 else magnitude
        comp >>= 10
        squares += q[i] * q[i]
    q[largest] = math.sqrt(max(0.0, 1.0 - squares))
    return q[0], q[1], q[2], q[3]


def smooth_step(s: float) -> float:
    """Rest-to-rest 7th-order polynomial on [0, 1] (zero velocity, acceleration and jerk at both ends),
    the shape of the firmware's go_to/take-off/land plans (planner.c piecewise_plan_7th_order_no_jerk)."""
    s = min(1.0, max(0.0, s))
    return s**4 * (35 - 84 * s + 70 * s**2 - 20 * s**3)


class Plan(NamedTuple):
    """A high-level segment from ``start`` to ``end`` [m] (yaw [rad]) over ``duration_s`` from ``t0_s``."""

    start: np.ndarray
    end: np.ndarray
    yaw_start: float
    yaw_end: float
    t0_s: float
    duration_s: float
    land: bool = False
    linear: bool = False  # go_to(linear=True): constant velocity from start to end (the firmware plans the line)


def plan_point(plan: Plan, now_s: float) -> tuple[np.ndarray, float, bool]:
    """(position [m], yaw [rad], finished) of ``plan`` at ``now_s``."""
    s = (now_s - plan.t0_s) / plan.duration_s
    k = min(max(s, 0.0), 1.0) if plan.linear else smooth_step(s)
    return plan.start + (plan.end - plan.start) * k, plan.yaw_start + (plan.yaw_end - plan.yaw_start) * k, s >= 1.0


POLY4D_PIECE_BYTES = 4 * 8 * 4 + 4  # x, y, z, yaw: 8 float coefficients each, then the duration (cflib mem Poly4D)


class Trajectory(NamedTuple):
    """A defined trajectory: ``coeffs`` (pieces, 4, 8) polynomial coefficients, ``durations_s`` (pieces,)."""

    coeffs: np.ndarray
    durations_s: np.ndarray


def parse_poly4d(memory: bytes, offset: int, n_pieces: int) -> Trajectory:
    """Read ``n_pieces`` uncompressed poly4d pieces from trajectory ``memory`` at byte ``offset``."""
    end = offset + n_pieces * POLY4D_PIECE_BYTES
    if n_pieces <= 0 or offset < 0 or end > len(memory):
        raise ValueError("trajectory outside the trajectory memory")
    raw = np.frombuffer(memory[offset:end], dtype="<f4").reshape(n_pieces, 33).astype(float)
    coeffs, durations = raw[:, :32].reshape(n_pieces, 4, 8), raw[:, 32]
    if not (np.isfinite(raw).all() and (durations > 0).all()):
        raise NonFinite("trajectory with non-finite coefficients or non-positive durations")
    return Trajectory(coeffs, durations)


def trajectory_point(traj: Trajectory | CompressedTrajectory, t_s: float) -> tuple[np.ndarray, float, bool]:
    """(x, y, z [m], yaw [rad], finished) of ``traj`` at ``t_s`` seconds from its start."""
    if isinstance(traj, CompressedTrajectory):
        return compressed_point(traj, t_s)
    ends = np.cumsum(traj.durations_s)
    total = float(ends[-1])
    t = min(max(t_s, 0.0), total)
    k = min(int(np.searchsorted(ends, t, side="right")), len(ends) - 1)
    local = t - (ends[k] - traj.durations_s[k])
    powers = local ** np.arange(8)
    values = traj.coeffs[k] @ powers
    return values[:3], float(values[3]), t_s >= total


def seventh_order_no_jerk(duration_s: float, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Coefficients (k, 8), ascending powers, of the degree-7 polynomials that meet position, velocity and
    acceleration at both ends with zero jerk there (the firmware planner's ``piecewise_plan_7th_order_no_jerk``).

    ``start`` and ``end`` are (3, k): rows position, velocity, acceleration; columns the axes.
    """
    t = float(duration_s)
    rows = []
    for at in (0.0, t):
        for order in range(4):  # value, 1st, 2nd and 3rd derivative of sum c_i t^i
            rows.append([math.perm(i, order) * at ** (i - order) if i >= order else 0.0 for i in range(8)])
    a = np.array(rows)
    zero = np.zeros((1, np.shape(start)[1]))
    b = np.vstack([start, zero, end, zero])  # (8, k)
    return np.linalg.solve(a, b).T


def spiral_trajectory(pos0: np.ndarray, yaw0_rad: float, sideways: bool, clockwise: bool, angle_rad: float,
                      r0_m: float, rf_m: float, ascent_m: float, duration_s: float) -> Trajectory:  # fmt: skip
    """The high-level commander's spiral as one poly4d piece: from ``pos0`` [m] at ``yaw0_rad``, turn
    ``angle_rad`` (at most 2 pi either way) about a centre ``r0_m`` away, the radius going to ``rf_m`` and the
    height changing by ``ascent_m`` over ``duration_s``; forward (the drone faces along its path) or
    ``sideways`` (it faces along the radius). The yaw turns with the path.

    The geometry follows the firmware planner's ``plan_spiral_from`` (planner.c): forward, the centre is
    to the drone's left (counter-clockwise) or right (``clockwise``); sideways, behind it (counter-clockwise)
    or ahead of it (``clockwise``). The piece is a degree-7 polynomial through the spiral's end points,
    velocities and accelerations, exact at both ends and an approximation between (the firmware's
    documentation advises segments of 90 degrees or less).
    """
    angle = min(max(angle_rad, -2 * math.pi), 2 * math.pi)
    r0, rf = max(r0_m, 0.0), max(rf_m, 0.0)
    sense = 1.0 if clockwise else -1.0
    omega = -sense * angle / duration_s  # [rad/s] yaw rate, and the rate of the angle about the centre
    dr, dz = (rf - r0) / duration_s, ascent_m / duration_s
    phi0 = math.atan2(math.sin(yaw0_rad), math.cos(yaw0_rad))
    phif = phi0 - sense * angle

    def rel(phi: float, r: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration (x, y) relative to the centre at angle ``phi`` and radius ``r``."""
        c, s_ = math.cos(phi), math.sin(phi)
        if sideways:
            p = np.array([-sense * r * c, -sense * r * s_])
            v = sense * np.array([r * s_ * omega - dr * c, -r * c * omega - dr * s_])
            a = sense * np.array([r * c * omega**2 + 2 * dr * s_ * omega, r * s_ * omega**2 - 2 * dr * c * omega])
        else:
            p = np.array([-sense * r * s_, sense * r * c])
            v = np.array([-sense * (r * c * omega + dr * s_), sense * (-r * s_ * omega + dr * c)])
            a = sense * np.array([r * s_ * omega**2 - 2 * dr * c * omega, -r * c * omega**2 - 2 * dr * s_ * omega])
        return p, v, a

    p0, v0, a0 = rel(phi0, r0)
    pf, vf, af = rel(phif, rf)
    centre = np.asarray(pos0[:2], float) - p0
    z0 = float(pos0[2])
    start = np.array([[*(centre + p0), z0, phi0], [*v0, dz, omega], [*a0, 0.0, 0.0]])
    end = np.array([[*(centre + pf), z0 + ascent_m, phif], [*vf, dz, omega], [*af, 0.0, 0.0]])
    coeffs = seventh_order_no_jerk(duration_s, start, end)  # (4, 8): x, y, z, yaw
    return Trajectory(coeffs[None], np.array([float(duration_s)]))


class CompressedTrajectory(NamedTuple):
    """A compressed trajectory (cflib ``CompressedStart`` + ``CompressedSegment``): per segment a
    Bezier curve per axis from the previous segment's end. ``controls[k][a]`` holds the control
    points (P0 included) of axis a (x, y, z [m], yaw [rad]) in segment k; ``durations_s`` (k,)."""

    controls: tuple[tuple[np.ndarray, ...], ...]
    durations_s: np.ndarray


_BEZIER_POINTS = {0: 0, 1: 1, 2: 3, 3: 7}  # 2-bit element type -> control points stored (pptraj_compressed.h)


def parse_compressed(memory: bytes, offset: int, n_pieces: int) -> CompressedTrajectory:
    """Read a compressed trajectory at ``offset``: a start ``<hhhh`` (mm, mm, mm, 0.1 deg), then segments
    of a type byte (2 bits per axis), a ``uint16`` duration [ms] and the int16 control points.
    Reading stops after ``n_pieces`` segments, at a zero-duration segment, or at the memory's end."""
    x, y, z, yaw = struct.unpack_from("<hhhh", memory, offset)
    last = [x / 1000, y / 1000, z / 1000, math.radians(yaw / 10)]
    at, controls, durations = offset + 8, [], []
    while len(controls) < n_pieces and at + 3 <= len(memory):
        types, duration_ms = struct.unpack_from("<BH", memory, at)
        if duration_ms == 0:
            break
        at += 3
        axes = []
        for a in range(4):
            n = _BEZIER_POINTS[(types >> (2 * a)) & 3]
            raw = struct.unpack_from(f"<{n}h", memory, at)
            at += 2 * n
            pts = [v / 1000 for v in raw] if a < 3 else [math.radians(v / 10) for v in raw]
            axes.append(np.array([last[a], *pts]))
            last[a] = axes[-1][-1]
        controls.append(tuple(axes))
        durations.append(duration_ms / 1000)
    if not controls:
        raise ValueError("compressed trajectory without segments")
    return CompressedTrajectory(tuple(controls), np.array(durations))


def _bezier(points: np.ndarray, s: float) -> float:
    n = len(points) - 1
    if n == 0:
        return float(points[0])
    return float(sum(math.comb(n, i) * (1 - s) ** (n - i) * s**i * p for i, p in enumerate(points)))


def compressed_point(traj: CompressedTrajectory, t_s: float) -> tuple[np.ndarray, float, bool]:
    """(x, y, z [m], yaw [rad], finished) of a compressed trajectory at ``t_s`` from its start."""
    ends = np.cumsum(traj.durations_s)
    t = min(max(t_s, 0.0), float(ends[-1]))
    k = min(int(np.searchsorted(ends, t, side="right")), len(ends) - 1)
    s = (t - (ends[k] - traj.durations_s[k])) / traj.durations_s[k]
    values = [_bezier(pts, s) for pts in traj.controls[k]]
    return np.array(values[:3]), values[3], t_s >= float(ends[-1])
