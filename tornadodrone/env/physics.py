"""The batched physics kernel: N drones advanced ``n_substeps`` physics steps, compiled with numba.

One physics step of drone ``i`` (the loop body of :func:`_advance`) is a chain of plain functions:
onboard controller (:mod:`tornadodrone.env.controllers`) -> motors -> rotor forces with ground
effect and drag, wind and jet (:mod:`tornadodrone.env.dynamics`) -> semi-implicit Euler with a
unit quaternion -> pad motion, pad and floor contact (:mod:`tornadodrone.env.contact`) -> the
landing events shared with the PyBullet world. The setpoint reaches the controller through the
radio's delay ring, and the new state goes into the measurement ring (:mod:`tornadodrone.env.delay`).
The kernel reads and writes the typed records of :mod:`tornadodrone.env.records`; the loop over
drones is compiled (and split over threads for large ``n``); there is no per-drone Python code.
"""

from __future__ import annotations

import math
import os

import numba
import numpy as np
from numba import njit, prange

from tornadodrone.env import contact, controllers, delay, dynamics, onboard, records
from tornadodrone.env.contact import (  # noqa: F401  (re-exported: the codes live in contact)
    CRASH_ARENA,
    CRASH_FLOOR,
    CRASH_HARD_LANDING,
    CRASH_NONE,
    CRASH_PAD_SIDE,
    CRASH_SLID_OFF,
    CRASH_TILT,
    CRASHED,
    FLYING,
    LANDED,
    SUCCESS,
)
from tornadodrone.env.dynamics import jet_force, quat_to_rot  # noqa: F401  (re-exported)
from tornadodrone.env.records import WorldArrays, WorldParams


@njit(cache=True, error_model="numpy")
def _wind(px, py, pz, ext, pad_pos, Rp, jet_origin, jet_dir, jet_rpm, P):
    """Training wind ``ext`` plus the pad's jet [N, world] (3-tuples in and out)."""
    wfx, wfy, wfz = ext
    if jet_rpm > 0.0:
        jx, jy, jz = dynamics.pad_jet_force(px, py, pz, pad_pos, Rp, jet_origin, jet_dir, jet_rpm, P)
        wfx += jx
        wfy += jy
        wfz += jz
    return wfx, wfy, wfz


@njit(cache=True, error_model="numpy")
def _rotors(kind, i, q, R, pos, vel, omega, tick, tx, ty, tz, tyaw, cmd_rpm, motors_on, rpm, cs, Pc):
    """Controller -> commanded rpm -> actual rpm (through the rotor lag); stopped motors give 0.

    For :func:`command_rotors`; :func:`_advance` writes the same few lines inline, since an
    array passed into a compiled call costs reference counting on every physics step.
    """
    if not motors_on[i]:
        return 0.0, 0.0, 0.0, 0.0
    c = controllers.command(
        kind, tick[i], Pc, cs, i, tx, ty, tz, tyaw,
        pos[i, 0], pos[i, 1], pos[i, 2], vel[i, 0], vel[i, 1], vel[i, 2], q, R, omega[i, 0], omega[i, 1],
        omega[i, 2], cmd_rpm[i, 0], cmd_rpm[i, 1], cmd_rpm[i, 2], cmd_rpm[i, 3],
    )  # fmt: skip
    cmd_rpm[i, 0], cmd_rpm[i, 1], cmd_rpm[i, 2], cmd_rpm[i, 3] = c
    return _motor_lag(c, rpm[i, 0], rpm[i, 1], rpm[i, 2], rpm[i, 3], Pc.motor_lag)


@njit(cache=True, inline="always", error_model="numpy")
def _motor_lag(c, r0, r1, r2, r3, a):
    """First-order rotor speeds [rpm]: last ``r*`` moved the fraction ``a`` towards the command ``c``.

    ``a = 1 - exp(-dt / tau)`` is the exact step of ``d rpm / dt = (cmd - rpm) / tau`` for a command
    held over the step; ``a = 1`` (tau 0) is no lag, the command itself, bit for bit.
    """
    if a >= 1.0:
        return c
    return r0 + a * (c[0] - r0), r1 + a * (c[1] - r1), r2 + a * (c[2] - r2), r3 + a * (c[3] - r3)


@njit(cache=True, nogil=True, error_model="numpy")
def _advance(lo, hi, n_ticks, kind, LA, LP):
    """Advance drone ``i`` in ``lo..hi-1`` by ``n_ticks[i]`` physics steps with controller ``kind``.

    ``LA``, ``LP``: :func:`~tornadodrone.env.records.leaves` of the records. The records are
    rebuilt and unpacked into arrays once, here, and the per-step functions take scalars
    and tuples: an array held across a compiled call costs reference counting on every step.
    """
    A, P = records.arrays_from_leaves(LA), records.params_from_leaves(LP)
    pos, quat, vel, omega, rpm, t_s, tick = A.state
    mass, kf, km = A.airframe
    sp_pos, sp_yaw = A.setpoint
    cmd_rpm, motors_on = A.motors
    cs = A.ctrl
    pad_pos, pad_vel, pad_rot, jet_origin, jet_dir, jet_rpm = A.pad
    ext_force, wind_force = A.wind
    ev = A.events
    status, crash_code, dwell_s = ev.status, ev.crash_code, ev.dwell_s
    meas_ring, sp_ring, vel_alpha = A.delay
    B = A.onboard
    radio_delay = sp_ring.shape[1] > 1  # decided once: without delays the kernel's loop is as before
    ph, C, OB, Pc = P
    dt = ph.dt_s
    estimated = OB.estimator_on > 0.0  # the controller flies on the onboard estimate
    tilted = OB.tilt_on > 0.0  # thrust-axis tilt and per-rotor spread
    disturbed = OB.dist_on > 0.0  # the coloured force and torque
    est, dist = B.est, B.disturbance
    for i in range(lo, hi):
        sensed = meas_ring.shape[1] > 1 or vel_alpha[i] < 1.0
        if disturbed:
            onboard.disturbance_step(i, tick[i], n_ticks[i], dt, B, OB)
        for _ in range(n_ticks[i]):
            px, py, pz = pos[i, 0], pos[i, 1], pos[i, 2]
            vx, vy, vz = vel[i, 0], vel[i, 1], vel[i, 2]
            wx, wy, wz = omega[i, 0], omega[i, 1], omega[i, 2]
            q = (quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3])
            R = dynamics.quat_to_rot(q[0], q[1], q[2], q[3])
            pad_p, Rp = (pad_pos[i, 0], pad_pos[i, 1], pad_pos[i, 2]), (
                pad_rot[i, 0, 0], pad_rot[i, 0, 1], pad_rot[i, 0, 2],
                pad_rot[i, 1, 0], pad_rot[i, 1, 1], pad_rot[i, 1, 2],
                pad_rot[i, 2, 0], pad_rot[i, 2, 1], pad_rot[i, 2, 2],
            )  # fmt: skip

            # --- forces ---------------------------------------------------------------------
            tx, ty, tz, tyaw = sp_pos[i, 0], sp_pos[i, 1], sp_pos[i, 2], sp_yaw[i]
            if radio_delay:
                tx, ty, tz, tyaw = delay.setpoint(i, tick[i], tx, ty, tz, tyaw, sp_ring)
            # What the controller believes: the onboard estimate, or the truth.
            bx, by, bz, bvx, bvy, bvz = px, py, pz, vx, vy, vz
            if estimated:
                onboard.estimator_tick(i, tick[i], B, OB, px, py, pz, vx, vy, vz)
                bx, by, bz, bvx, bvy, bvz = est[i, 0], est[i, 1], est[i, 2], est[i, 3], est[i, 4], est[i, 5]
            if motors_on[i]:
                c = controllers.command(
                    kind, tick[i], Pc, cs, i, tx, ty, tz, tyaw,
                    bx, by, bz, bvx, bvy, bvz, q, R, wx, wy, wz,
                    cmd_rpm[i, 0], cmd_rpm[i, 1], cmd_rpm[i, 2], cmd_rpm[i, 3],
                )  # fmt: skip
                cmd_rpm[i, 0], cmd_rpm[i, 1], cmd_rpm[i, 2], cmd_rpm[i, 3] = c
                r0, r1, r2, r3 = _motor_lag(c, rpm[i, 0], rpm[i, 1], rpm[i, 2], rpm[i, 3], Pc.motor_lag)
            else:
                r0, r1, r2, r3 = 0.0, 0.0, 0.0, 0.0
            rpm[i, 0], rpm[i, 1], rpm[i, 2], rpm[i, 3] = r0, r1, r2, r3
            if tilted:  # each rotor's own thrust factor, as an equivalent rotor speed
                g = B.rotor_gain
                r0, r1, r2, r3 = r0 * g[i, 0], r1 * g[i, 1], r2 * g[i, 2], r3 * g[i, 3]
            thrust, tau_x, tau_y, tau_z = dynamics.rotor_wrench(
                r0, r1, r2, r3, kf[i], km[i], px, py, pz, R, pad_p, Rp, C.pad_half_m, ph
            )
            dbx, dby, dbz = dynamics.body_drag(r0, r1, r2, r3, vx, vy, vz, R, ph)
            if tilted:  # the thrust axis leans from body z: a tilt about body y pushes +x, about body x pushes -y
                dbx += thrust * B.thrust_tilt[i, 1]
                dby -= thrust * B.thrust_tilt[i, 0]
            ext = (ext_force[i, 0], ext_force[i, 1], ext_force[i, 2])
            jet_o = (jet_origin[i, 0], jet_origin[i, 1], jet_origin[i, 2])
            jet_d = (jet_dir[i, 0], jet_dir[i, 1], jet_dir[i, 2])
            wfx, wfy, wfz = _wind(px, py, pz, ext, pad_p, Rp, jet_o, jet_d, jet_rpm[i], ph)
            wind_force[i, 0], wind_force[i, 1], wind_force[i, 2] = wfx, wfy, wfz
            if disturbed:  # turbulence: a world-frame force (not wind: wind_force leaves it out) and a body torque
                wfx, wfy, wfz = wfx + dist[i, 0], wfy + dist[i, 1], wfz + dist[i, 2]
                tau_x, tau_y, tau_z = tau_x + dist[i, 3], tau_y + dist[i, 4], tau_z + dist[i, 5]

            # --- integrate ------------------------------------------------------------------
            px, py, pz, vx, vy, vz = dynamics.integrate_translation(
                px, py, pz, vx, vy, vz, R, dbx, dby, dbz + thrust, wfx, wfy, wfz, mass[i], ph
            )
            qx, qy, qz, qw, wx, wy, wz = dynamics.integrate_rotation(
                quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3], wx, wy, wz, tau_x, tau_y, tau_z, ph
            )
            R = dynamics.quat_to_rot(qx, qy, qz, qw)

            # --- the pad moves; contact; landing events -------------------------------------
            pad_pos[i, 0] += pad_vel[i, 0] * dt
            pad_pos[i, 1] += pad_vel[i, 1] * dt
            pad_pos[i, 2] += pad_vel[i, 2] * dt
            pad_p = (pad_pos[i, 0], pad_pos[i, 1], pad_pos[i, 2])
            pad_v = (pad_vel[i, 0], pad_vel[i, 1], pad_vel[i, 2])
            px, py, pz, vx, vy, vz, wx, wy, wz, on_top, side, floor, u, v, w, below, cos_pad, rvx, rvy, rvz = (
                contact.resolve_contact(px, py, pz, vx, vy, vz, wx, wy, wz, R, pad_p, Rp, pad_v, C, ph.g, dt)
            )
            speed = math.sqrt(rvx * rvx + rvy * rvy + rvz * rvz)
            st, crash, dwell, on, touchdown = contact.judge(
                status[i], crash_code[i], dwell_s[i], motors_on[i], on_top, side, floor, u, v, w, below,
                cos_pad, speed, R[8], px, py, pz, dt, C,
            )  # fmt: skip
            if touchdown:
                contact.record_touchdown(i, ev, u, v, w, rvx, rvy, rvz, cos_pad, t_s[i] + dt)
            contact.record_rest(i, ev, status[i], st, u, v)
            status[i], crash_code[i], dwell_s[i], motors_on[i] = st, crash, dwell, on

            pos[i, 0], pos[i, 1], pos[i, 2] = px, py, pz
            vel[i, 0], vel[i, 1], vel[i, 2] = vx, vy, vz
            omega[i, 0], omega[i, 1], omega[i, 2] = wx, wy, wz
            quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3] = qx, qy, qz, qw
            t_s[i] += dt
            tick[i] += 1
            if sensed:
                delay.record(i, tick[i], meas_ring, vel_alpha[i], px, py, pz, vx, vy, vz, qx, qy, qz, qw, wx, wy,
                             wz, pad_pos[i, 0], pad_pos[i, 1], pad_pos[i, 2])  # fmt: skip


# Below this many drones thread start-up costs more than it saves (measured on 2 cores).
PARALLEL_MIN_DRONES = 256


_leaves_cache: dict[int, tuple] = {}


def _leaves(rec: tuple) -> tuple:
    """:func:`records.leaves`, remembered for the few records in use (a World keeps its records)."""
    hit = _leaves_cache.get(id(rec))
    if hit is None or hit[0] is not rec:
        if len(_leaves_cache) >= 16:
            _leaves_cache.clear()
        hit = _leaves_cache[id(rec)] = (rec, records.leaves(rec))
    return hit[1]


def step_drones(
    n_substeps: int | np.ndarray, controller_id: int, arrays: WorldArrays, params: WorldParams
) -> None:
    """Advance every drone ``n_substeps`` physics steps in place.

    Args:
        n_substeps: physics steps to take, for all drones or (n,) int64 per drone.
        controller_id: onboard controller, an id of :mod:`tornadodrone.env.controllers`
            (``DIRECT_RPM``: hold ``arrays.motors.cmd_rpm``).
        arrays: every state record, modified in place.
        params: every constant.
    """
    LA, LP = _leaves(arrays), _leaves(params)
    n = arrays.state.pos.shape[0]
    n_ticks = np.full(n, n_substeps, dtype=np.int64) if np.ndim(n_substeps) == 0 else n_substeps
    # Small batches never start numba's threads (get_num_threads launches them).
    n_threads = 1 if n < PARALLEL_MIN_DRONES else numba.get_num_threads()
    if n_threads < 2:
        _advance(0, n, n_ticks, controller_id, LA, LP)
        return
    _parallel_advance(4 * n_threads, n, n_ticks, controller_id, LA, LP)


# The parameter leaves (LP) are ~140 floats; parfors unpack tuples only up to this size (default 100).
numba.config.PARFOR_MAX_TUPLE_SIZE = max(numba.config.PARFOR_MAX_TUPLE_SIZE, 512)


@njit(cache=True, parallel=True, error_model="numpy")
def _parallel_advance(n_chunks, n, n_ticks, kind, LA, LP):
    """:func:`_advance` over ``n_chunks`` contiguous slices of the drones, on numba's threads."""
    for c in prange(n_chunks):
        _advance(c * n // n_chunks, (c + 1) * n // n_chunks, n_ticks, kind, LA, LP)


def start_threads(layer: str | None = None) -> int:
    """Start numba's threads now (they start on the first batch of ``PARALLEL_MIN_DRONES`` or more).

    numba's OpenMP layer shares libgomp with torch, and starting it sets the OpenMP thread count
    back to every core, undoing an earlier ``torch.set_num_threads`` (each "1-thread"
    training ran two busy OpenMP threads, and two trainings on 2 cores ran 10x slower). Whoever
    sets torch's threads calls this first; later parallel steps leave the count alone.

    Args:
        layer: the numba threading layer to start, if none has started yet and
            ``NUMBA_THREADING_LAYER`` is unset. Training asks for ``workqueue``, which leaves
            libgomp alone (two 1-thread trainings on 2 cores: 4 % slower each than alone, against
            12 % with the OpenMP layer started); evaluation keeps numba's default, whose parallel
            kernel is about twice as fast at N = 1024 here.

    Returns:
        numba's thread count.
    """
    if layer is not None and os.environ.get("NUMBA_THREADING_LAYER") is None:
        try:
            numba.threading_layer()  # raises until a layer has started
        except ValueError:
            numba.config.THREADING_LAYER = layer
    return numba.get_num_threads()


def set_threads(n: int) -> None:
    """Number of threads the parallel kernel may use."""
    numba.set_num_threads(max(1, min(n, numba.config.NUMBA_NUM_THREADS)))


@njit(cache=True, error_model="numpy")
def _command_rotors(kind, LA, LP):
    A, P = records.arrays_from_leaves(LA), records.params_from_leaves(LP)
    s, sp, mo = A.state, A.setpoint, A.motors
    for i in range(s.quat.shape[0]):
        q = (s.quat[i, 0], s.quat[i, 1], s.quat[i, 2], s.quat[i, 3])
        R = dynamics.quat_to_rot(q[0], q[1], q[2], q[3])
        tx, ty, tz, tyaw = delay.setpoint(i, s.tick[i], sp.pos[i, 0], sp.pos[i, 1], sp.pos[i, 2], sp.yaw[i],
                                          A.delay.setpoint)  # fmt: skip
        s.rpm[i, 0], s.rpm[i, 1], s.rpm[i, 2], s.rpm[i, 3] = _rotors(
            kind, i, q, R, s.pos, s.vel, s.omega, s.tick, tx, ty, tz, tyaw, mo.cmd_rpm, mo.on, s.rpm, A.ctrl, P.ctrl
        )


def command_rotors(controller_id: int, arrays: WorldArrays, params: WorldParams) -> None:
    """Controller and motors of every drone for one physics step: sets ``arrays.state.rpm`` (other backends)."""
    _command_rotors(controller_id, _leaves(arrays), _leaves(params))


@njit(cache=True, error_model="numpy")
def _landing_events(on_top, pad_side, floor, LA, LP):
    A, P = records.arrays_from_leaves(LA), records.params_from_leaves(LP)
    contact.update_events_batch(on_top, pad_side, floor, A.state, A.pad, A.events, A.motors, P.contact, P.phys.dt_s)


def landing_events(
    on_top: np.ndarray, pad_side: np.ndarray, floor: np.ndarray, arrays: WorldArrays, params: WorldParams
) -> None:
    """The shared landing events for contacts found by another backend: (n,) bool each (see :mod:`contact`)."""
    _landing_events(on_top, pad_side, floor, _leaves(arrays), _leaves(params))


@njit(cache=True, error_model="numpy")
def _record_delays(LA):
    A = records.arrays_from_leaves(LA)
    s, pad, d = A.state, A.pad, A.delay
    for i in range(s.pos.shape[0]):
        delay.record(
            i, s.tick[i], d.meas, d.vel_alpha[i], s.pos[i, 0], s.pos[i, 1], s.pos[i, 2], s.vel[i, 0], s.vel[i, 1],
            s.vel[i, 2], s.quat[i, 0], s.quat[i, 1], s.quat[i, 2], s.quat[i, 3], s.omega[i, 0], s.omega[i, 1],
            s.omega[i, 2], pad.pos[i, 0], pad.pos[i, 1], pad.pos[i, 2],
        )  # fmt: skip


def record_delays(arrays: WorldArrays) -> None:
    """Every drone's state after its physics step into its measurement ring (other backends, after ``tick += 1``)."""
    _record_delays(_leaves(arrays))
