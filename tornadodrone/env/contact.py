"""Contact with pad and floor, and the landing events: ONE state machine for both backends.

:func:`update_events` is the landing state machine. The numba kernel
(:mod:`tornadodrone.env.physics`) feeds it the contacts it resolves itself
(:func:`resolve_contact`); the PyBullet world (:mod:`tornadodrone.env.bullet`) feeds it the
contacts PyBullet reports, through :func:`update_events_batch`. The rules, in the order applied
within one physics step:

1. touchdown: first contact with the pad top while FLYING records ``td_*`` and is LANDED, or
   CRASHED/HARD_LANDING when the drone-vs-pad speed or tilt exceeds the limits; with
   ``cut_motors`` it cuts the motors, at once or ``cut_delay_s`` later (a flight cuts them when
   mocap has seen the touchdown, so the motors push on meanwhile);
2. a FLYING or LANDED drone against a side of the pad block: CRASHED/PAD_SIDE;
3. a FLYING or LANDED drone touching the floor: CRASHED/FLOOR;
4. FLYING: tilt beyond ``crash_tilt`` is CRASHED/TILT, outside the arena CRASHED/ARENA;
5. LANDED: off the top's square, or out of contact and more than ``lift_off_m`` above it
   (bounced or lifted off: the dwell needs the drone on the pad), is CRASHED/SLID_OFF;
   otherwise the dwell grows by dt (the touchdown step counts) and reaching ``land_dwell_s``
   is SUCCESS, which records the offset at rest (``rest_offset``).

On the pad top a drone arriving faster than ``BOUNCE_MIN_MPS`` along the normal bounces back with
``restitution`` of that speed; slower contact rests.

Every crash cuts the motors when ``cut_motors`` is set.
"""

from __future__ import annotations

import math

from numba import njit

from tornadodrone.env.dynamics import quat_to_rot

FLYING, LANDED, SUCCESS, CRASHED = 0, 1, 2, 3
# Below this normal speed [m/s] a contact rests instead of bouncing: a resting drone gains g * dt
# (1 cm/s at 1 kHz) towards the pad every tick, and that must not make it hop.
BOUNCE_MIN_MPS = 0.1
CRASH_NONE, CRASH_TILT, CRASH_FLOOR, CRASH_PAD_SIDE, CRASH_ARENA, CRASH_HARD_LANDING, CRASH_SLID_OFF = range(7)


@njit(cache=True, inline="always", error_model="numpy")
def pad_frame(px, py, pz, pad_pos, Rp, R, C):
    """Centre in the pad frame ``(u, v, w)`` [m], drone-vs-pad tilt cosine, and ``below`` [m].

    ``pad_pos`` [m, world] 3-tuple, ``Rp`` pad -> world and ``R`` body -> world row-major 9-tuples.

    ``below`` is how far the body's lowest point lies below its centre along the pad normal.
    """
    rad = C.drone_radius_m
    hh = 0.5 * C.drone_height_m
    nx, ny, nz = Rp[2], Rp[5], Rp[8]
    dx, dy, dz = px - pad_pos[0], py - pad_pos[1], pz - pad_pos[2]
    u = Rp[0] * dx + Rp[3] * dy + Rp[6] * dz
    v = Rp[1] * dx + Rp[4] * dy + Rp[7] * dz
    w = nx * dx + ny * dy + nz * dz
    cos_pad = min(1.0, abs(R[2] * nx + R[5] * ny + R[8] * nz))
    below = hh * cos_pad + rad * math.sqrt(max(0.0, 1.0 - cos_pad * cos_pad))
    return u, v, w, cos_pad, below


@njit(cache=True, inline="always", error_model="numpy")
def _crash(code, motors_on, C):
    return CRASHED, code, motors_on and not C.cut_motors > 0.0


@njit(cache=True, inline="always", error_model="numpy")
def judge(
    status, crash, dwell_s, motors_on, on_top, pad_side, floor, u, v, w, below, cos_pad, speed, up_cos, px, py, pz,
    dt, C,
):  # fmt: skip
    """One physics step of one drone's landing state (the rules in the module docstring).

    Args: the drone's ``status``, ``crash`` code, ``dwell_s`` [s] and ``motors_on`` before the
    step; ``on_top``/``pad_side``/``floor`` what it touched; ``u, v, w`` [m] its centre in the
    pad frame and ``below`` [m], ``cos_pad`` from :func:`pad_frame`; ``speed`` [m/s] drone-vs-pad
    speed as it arrived; ``up_cos`` cosine of its tilt from world z; ``p*`` [m, world] centre.

    Returns:
        ``(status, crash, dwell_s, motors_on, touchdown)``; on ``touchdown`` the caller records
        the ``td_*`` fields (:func:`record_touchdown`).
    """
    touchdown = False
    if on_top and status == FLYING:
        touchdown = True
        if C.cut_motors > 0.0 and C.cut_delay_s <= 0.0:  # touchdown cuts the motors at once
            motors_on = False
        if speed > C.land_max_speed_mps or math.acos(cos_pad) > C.land_max_tilt_rad:
            status, crash, motors_on = _crash(CRASH_HARD_LANDING, motors_on, C)
        else:
            status, dwell_s = LANDED, 0.0
    elif pad_side and (status == FLYING or status == LANDED):
        status, crash, motors_on = _crash(CRASH_PAD_SIDE, motors_on, C)
    if floor and (status == FLYING or status == LANDED):
        status, crash, motors_on = _crash(CRASH_FLOOR, motors_on, C)
    half = C.pad_half_m
    if status == FLYING:
        if up_cos < C.crash_tilt_cos:
            status, crash, motors_on = _crash(CRASH_TILT, motors_on, C)
        elif abs(px) > C.arena_x or abs(py) > C.arena_y or pz > C.arena_z:
            status, crash, motors_on = _crash(CRASH_ARENA, motors_on, C)
    elif status == LANDED:
        if not on_top and w > below + C.lift_off_m or abs(u) > half or abs(v) > half:
            status, crash, motors_on = _crash(CRASH_SLID_OFF, motors_on, C)
        else:
            dwell_s += dt
            if motors_on and C.cut_motors > 0.0 and dwell_s >= C.cut_delay_s:
                motors_on = False  # the flight has seen the touchdown
            if dwell_s >= C.land_dwell_s:
                status = SUCCESS
    return status, crash, dwell_s, motors_on, touchdown


@njit(cache=True, inline="always", error_model="numpy")
def record_touchdown(i, ev, u, v, w, rvx, rvy, rvz, cos_pad, t_s):
    """Write drone ``i``'s touchdown record into the :class:`~tornadodrone.env.records.Events` ``ev``."""
    ev.td_pos[i, 0], ev.td_pos[i, 1], ev.td_pos[i, 2] = u, v, w
    ev.td_rel_vel[i, 0], ev.td_rel_vel[i, 1], ev.td_rel_vel[i, 2] = rvx, rvy, rvz
    ev.td_tilt[i] = math.acos(cos_pad)
    ev.td_offset[i] = math.sqrt(u * u + v * v)
    ev.td_time[i] = t_s


@njit(cache=True, inline="always", error_model="numpy")
def record_rest(i, ev, status_before, status_after, u, v):
    """On the step a landing becomes SUCCESS, write drone ``i``'s offset at rest [m] into ``ev``."""
    if status_after == SUCCESS and status_before != SUCCESS:
        ev.rest_offset[i] = math.sqrt(u * u + v * v)


@njit(cache=True, inline="always", error_model="numpy")
def update_events(i, ev, motors, on_top, pad_side, floor, u, v, w, below, cos_pad, rvx, rvy, rvz, up_cos,
                  px, py, pz, t_end_s, dt, C):  # fmt: skip
    """:func:`judge` drone ``i`` and write the outcome into ``ev`` and ``motors`` (``t_end_s``: time after the step)."""
    speed = math.sqrt(rvx * rvx + rvy * rvy + rvz * rvz)
    st, crash, dwell, on, touchdown = judge(
        ev.status[i], ev.crash_code[i], ev.dwell_s[i], motors.on[i], on_top, pad_side, floor, u, v, w, below,
        cos_pad, speed, up_cos, px, py, pz, dt, C,
    )  # fmt: skip
    if touchdown:
        record_touchdown(i, ev, u, v, w, rvx, rvy, rvz, cos_pad, t_end_s)
    record_rest(i, ev, ev.status[i], st, u, v)
    ev.status[i], ev.crash_code[i], ev.dwell_s[i], motors.on[i] = st, crash, dwell, on


@njit(cache=True, inline="always", error_model="numpy")
def update_events_batch(on_top, pad_side, floor, state, pad, ev, motors, C, dt):
    """:func:`update_events` for every drone from state arrays (the PyBullet world's call).

    ``on_top``, ``pad_side``, ``floor``: (n,) bool contacts of this step; ``state`` a
    :class:`~tornadodrone.env.records.DroneState` after the step (``t_s`` not yet advanced).
    """
    for i in range(state.pos.shape[0]):
        px, py, pz = state.pos[i, 0], state.pos[i, 1], state.pos[i, 2]
        R = quat_to_rot(state.quat[i, 0], state.quat[i, 1], state.quat[i, 2], state.quat[i, 3])
        u, v, w, cos_pad, below = pad_frame(px, py, pz, row3(pad.pos, i), rot9(pad.rot, i), R, C)
        rvx, rvy, rvz = (state.vel[i, 0] - pad.vel[i, 0], state.vel[i, 1] - pad.vel[i, 1],
                         state.vel[i, 2] - pad.vel[i, 2])  # fmt: skip
        update_events(i, ev, motors, on_top[i], pad_side[i], floor[i], u, v, w, below, cos_pad, rvx, rvy, rvz,
                      R[8], px, py, pz, state.t_s[i] + dt, dt, C)  # fmt: skip


@njit(cache=True, inline="always", error_model="numpy")
def row3(pos, i):
    """Row ``i`` of an (n, 3) array as a 3-tuple."""
    return pos[i, 0], pos[i, 1], pos[i, 2]


@njit(cache=True, inline="always", error_model="numpy")
def rot9(rot, i):
    """Rotation ``i`` of an (n, 3, 3) array as a row-major 9-tuple."""
    return (
        rot[i, 0, 0], rot[i, 0, 1], rot[i, 0, 2],
        rot[i, 1, 0], rot[i, 1, 1], rot[i, 1, 2],
        rot[i, 2, 0], rot[i, 2, 1], rot[i, 2, 2],
    )  # fmt: skip


@njit(cache=True, inline="always", error_model="numpy")
def _pad_top(px, py, pz, vx, vy, vz, pvx, pvy, pvz, nx, ny, nz, pen, mu_g_dt, restitution):
    """On the pad top: project out by ``pen`` [m], bounce or drop the inward normal velocity, Coulomb slip."""
    px += nx * pen
    py += ny * pen
    pz += nz * pen
    rvx, rvy, rvz = vx - pvx, vy - pvy, vz - pvz
    vn = rvx * nx + rvy * ny + rvz * nz
    arrive = (rvx, rvy, rvz)
    if vn < 0.0:
        k = 1.0 + restitution if -vn > BOUNCE_MIN_MPS else 1.0
        rvx, rvy, rvz = rvx - k * vn * nx, rvy - k * vn * ny, rvz - k * vn * nz
    # Coulomb friction with the pad slows the tangential slip by mu*g per second.
    slip = math.sqrt(rvx * rvx + rvy * rvy + rvz * rvz)
    if slip > 0.0:
        keep = max(0.0, slip - mu_g_dt) / slip
        rvx, rvy, rvz = rvx * keep, rvy * keep, rvz * keep
    return px, py, pz, pvx + rvx, pvy + rvy, pvz + rvz, arrive


@njit(cache=True, inline="always", error_model="numpy")
def _pad_side(px, py, pz, vx, vy, vz, pvx, pvy, pvz, u, v, Rp, half, rad):
    """Against a side of the pad block: push out through the nearest side, stop the inward motion."""
    if abs(u) - half > abs(v) - half:
        push = (half + rad - abs(u)) * (1.0 if u >= 0 else -1.0)
        sx, sy, sz = Rp[0], Rp[3], Rp[6]
    else:
        push = (half + rad - abs(v)) * (1.0 if v >= 0 else -1.0)
        sx, sy, sz = Rp[1], Rp[4], Rp[7]
    px += sx * push
    py += sy * push
    pz += sz * push
    rv = (vx - pvx) * sx + (vy - pvy) * sy + (vz - pvz) * sz
    if rv * push < 0.0:
        vx, vy, vz = vx - rv * sx, vy - rv * sy, vz - rv * sz
    return px, py, pz, vx, vy, vz


@njit(cache=True, inline="always", error_model="numpy")
def _floor(pz, vx, vy, vz, R8, hh, rad, mu_g_dt):
    """Floor contact: returns (touching, pz, vx, vy, vz) with the centre held above the floor."""
    floor_below = hh * abs(R8) + rad * math.sqrt(max(0.0, 1.0 - R8 * R8))
    if not pz < floor_below:
        return False, pz, vx, vy, vz
    if vz < 0.0:
        vz = 0.0
    sp = math.sqrt(vx * vx + vy * vy)
    if sp > 0.0:
        keep = max(0.0, sp - mu_g_dt) / sp
        vx, vy = vx * keep, vy * keep
    return True, floor_below, vx, vy, vz


@njit(cache=True, inline="always", error_model="numpy")
def resolve_contact(px, py, pz, vx, vy, vz, wx, wy, wz, R, pad_pos, Rp, pad_vel, C, g, dt):
    """Resolve pad and floor contact of one drone (the numba backend's collision model).

    Returns the corrected ``(px, py, pz, vx, vy, vz, wx, wy, wz)`` and the contact facts
    :func:`update_events` needs: ``(on_top, pad_side, floor, u, v, w, below, cos_pad, rvx, rvy, rvz)``.
    """
    half, rad = C.pad_half_m, C.drone_radius_m
    mu_g_dt = C.friction_mu * g * dt
    pvx, pvy, pvz = pad_vel[0], pad_vel[1], pad_vel[2]
    u, v, w, cos_pad, below = pad_frame(px, py, pz, pad_pos, Rp, R, C)
    on_top, side = False, False
    rvx, rvy, rvz = 0.0, 0.0, 0.0
    if abs(u) <= half and abs(v) <= half and w < below and w > -C.pad_height_m:
        on_top = True
        px, py, pz, vx, vy, vz, arrive = _pad_top(
            px, py, pz, vx, vy, vz, pvx, pvy, pvz, Rp[2], Rp[5], Rp[8], below - w, mu_g_dt, C.restitution
        )
        rvx, rvy, rvz = arrive
        wx, wy, wz = 0.0, 0.0, 0.0
    elif abs(u) < half + rad and abs(v) < half + rad and w < below and w > -C.pad_height_m - below:
        side = True
        px, py, pz, vx, vy, vz = _pad_side(px, py, pz, vx, vy, vz, pvx, pvy, pvz, u, v, Rp, half, rad)
    floor, pz, vx, vy, vz = _floor(pz, vx, vy, vz, R[8], 0.5 * C.drone_height_m, rad, mu_g_dt)
    if floor:
        wx, wy, wz = 0.0, 0.0, 0.0
    return px, py, pz, vx, vy, vz, wx, wy, wz, on_top, side, floor, u, v, w, below, cos_pad, rvx, rvy, rvz
