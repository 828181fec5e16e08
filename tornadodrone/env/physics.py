"""Batched Crazyflie physics, PID, wind jet and contact, compiled with numba.

Every function here works on plain arrays with a leading drone axis ``(n, ...)``. The kernel
:func:`step_drones` advances all drones by ``n_substeps`` physics steps: PID (optional) ->
rotor forces with ground effect and drag -> wind -> semi-implicit Euler with a unit
quaternion -> floor and pad contact -> landing bookkeeping. The loop over drones is compiled
(and parallel for large ``n``); there is no per-drone Python code.

Status codes (``status`` array) and crash codes (``crash_code``) are the ``Status`` and
``Crash`` enums in :mod:`tornadodrone.env.events`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from numba import njit, prange

from tornadodrone.env import crazyflie as cf

FLYING, LANDED, SUCCESS, CRASHED = 0, 1, 2, 3
CRASH_NONE, CRASH_TILT, CRASH_FLOOR, CRASH_PAD_SIDE, CRASH_ARENA, CRASH_HARD_LANDING, CRASH_SLID_OFF = range(7)


_DSL_GAINS = cf.PidGains()


class KernelParams(NamedTuple):
    """Constants of one world, flattened to floats so numba passes them by value."""

    dt_s: float
    g: float
    mass0_kg: float  # nominal mass the onboard PID assumes
    kf0: float  # nominal motor constant the onboard PID assumes
    jxx: float
    jyy: float
    jzz: float
    rotor_xy_m: float
    ge_coeff: float
    prop_radius_m: float
    ge_h_clip_m: float
    drag_xy: float
    drag_z: float
    pos_p_x: float
    pos_p_y: float
    pos_p_z: float
    pos_i_x: float
    pos_i_y: float
    pos_i_z: float
    pos_d_x: float
    pos_d_y: float
    pos_d_z: float
    pos_int_xy: float
    pos_int_z: float
    att_p_x: float
    att_p_y: float
    att_p_z: float
    att_i_x: float
    att_i_y: float
    att_i_z: float
    att_d_x: float
    att_d_y: float
    att_d_z: float
    att_int_rp: float
    att_int_yaw: float
    torque_limit: float
    pad_half_m: float  # half side of the pad's square top
    pad_height_m: float  # height of the pad block under its top
    drone_radius_m: float
    drone_height_m: float
    friction_mu: float
    arena_x: float  # arena is |x| <= arena_x, |y| <= arena_y, 0 <= z <= arena_z
    arena_y: float
    arena_z: float
    crash_tilt_cos: float  # cos of the tilt beyond which a flying drone has crashed
    land_max_speed_mps: float  # largest drone-vs-pad speed a touchdown may have
    land_max_tilt_rad: float  # largest drone-vs-pad tilt a touchdown may have
    land_dwell_s: float  # time on the pad after touchdown that makes a success
    jet_force_ref_n: float  # jet force at the nozzle at jet_rpm_ref
    jet_rpm_ref: float
    jet_nozzle_radius_m: float
    jet_spread: float  # growth of the jet half-width per metre along its axis
    cut_motors: float  # 1: touchdown and crashes cut the motors (the task); 0: they don't (firmware emulation)


def kernel_params(
    dt_s: float,
    *,
    pad_half_m: float,
    pad_height_m: float,
    friction_mu: float,
    arena_m: tuple[float, float, float],
    crash_tilt_rad: float,
    land_max_speed_mps: float,
    land_max_tilt_rad: float,
    land_dwell_s: float,
    jet_force_ref_n: float,
    jet_rpm_ref: float,
    jet_nozzle_radius_m: float,
    jet_spread: float,
    gains: cf.PidGains = _DSL_GAINS,
    cut_motors: bool = True,
) -> KernelParams:
    """Build the kernel constants from cf2x facts and the task geometry."""
    return KernelParams(
        dt_s, cf.GRAVITY_MPS2, cf.MASS_KG, cf.KF_N_PER_RPM2, *cf.INERTIA_KGM2,
        float(cf.ROTOR_XY_M[0, 0]), cf.GROUND_EFFECT_COEFF, cf.PROP_RADIUS_M,
        cf.GROUND_EFFECT_H_CLIP_M, cf.DRAG_COEFF_XY, cf.DRAG_COEFF_Z,
        *gains.pos_p, *gains.pos_i, *gains.pos_d, gains.pos_int_limit_xy, gains.pos_int_limit_z,
        *gains.att_p, *gains.att_i, *gains.att_d, gains.att_int_limit_rp, gains.att_int_limit_yaw,
        gains.torque_limit, pad_half_m, pad_height_m, cf.COLLISION_RADIUS_M,
        cf.COLLISION_HEIGHT_M, friction_mu, *arena_m, math.cos(crash_tilt_rad),
        land_max_speed_mps, land_max_tilt_rad, land_dwell_s, jet_force_ref_n, jet_rpm_ref,
        jet_nozzle_radius_m, jet_spread, float(cut_motors),
    )  # fmt: skip


@njit(cache=True, error_model="numpy")
def quat_to_rot(qx: float, qy: float, qz: float, qw: float):
    """Rotation matrix (row-major 9-tuple) of a unit quaternion [x, y, z, w], body -> world."""
    xx, yy, zz = qx * qx, qy * qy, qz * qz
    xy, xz, yz = qx * qy, qx * qz, qy * qz
    wx, wy, wz = qw * qx, qw * qy, qw * qz
    return (
        1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy),
        2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx),
        2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy),
    )  # fmt: skip


@njit(cache=True, error_model="numpy")
def jet_force(
    px: float, py: float, pz: float,
    ox: float, oy: float, oz: float,
    dx: float, dy: float, dz: float,
    rpm: float, force_ref_n: float, rpm_ref: float, nozzle_radius_m: float, spread: float,
):  # fmt: skip
    """Force [N, world] of an impeller jet on a drone at ``p``.

    Round turbulent jet from nozzle ``o`` along unit ``d``: half-width
    ``b(s) = r0 + spread*s`` grows linearly with the axial distance ``s``; momentum flux is
    conserved, so centre-line dynamic pressure, and with it the drag force on the drone,
    falls as ``(r0/b)^2``; across the jet it falls as ``exp(-(r/b)^2)``. Force scales with
    ``rpm^2`` (exit speed ~ rpm). Nothing acts upstream of the nozzle.
    """
    if rpm <= 0.0:
        return 0.0, 0.0, 0.0
    rx, ry, rz = px - ox, py - oy, pz - oz
    s = rx * dx + ry * dy + rz * dz
    if s <= 0.0:
        return 0.0, 0.0, 0.0
    ex, ey, ez = rx - s * dx, ry - s * dy, rz - s * dz
    r2 = ex * ex + ey * ey + ez * ez
    b = nozzle_radius_m + spread * s
    mag = force_ref_n * (rpm / rpm_ref) ** 2 * (nozzle_radius_m / b) ** 2 * math.exp(-r2 / (b * b))
    return mag * dx, mag * dy, mag * dz


@njit(cache=True, error_model="numpy")
def pid_rpm(tx, ty, tz, tyaw, px, py, pz, vx, vy, vz, R, wx, wy, wz, ipx, ipy, ipz, irx, iry, irz, P):
    """DSL cascaded PID: target position [m] and yaw [rad] -> rotor rpm.

    Scalars in, scalars out (no arrays, so the compiled call is cheap). ``R`` is the row-major
    rotation, ``w*`` body rates [rad/s], ``ip*``/``ir*`` the position and attitude integrals.
    Returns ``(rpm0, rpm1, rpm2, rpm3, ipx, ipy, ipz, irx, iry, irz)``.
    """
    dt = P.dt_s
    ex, ey, ez = tx - px, ty - py, tz - pz
    ix = min(max(ipx + ex * dt, -P.pos_int_xy), P.pos_int_xy)
    iy = min(max(ipy + ey * dt, -P.pos_int_xy), P.pos_int_xy)
    iz = min(max(ipz + ez * dt, -P.pos_int_z), P.pos_int_z)
    # Thrust vector [N, world]; the target velocity is zero, so D acts on -velocity.
    fx = P.pos_p_x * ex + P.pos_i_x * ix - P.pos_d_x * vx
    fy = P.pos_p_y * ey + P.pos_i_y * iy - P.pos_d_y * vy
    fz = P.pos_p_z * ez + P.pos_i_z * iz - P.pos_d_z * vz + P.mass0_kg * P.g
    scalar = max(0.0, fx * R[2] + fy * R[5] + fz * R[8])
    thrust_pwm = (math.sqrt(scalar / (4.0 * P.kf0)) - cf.PWM2RPM_CONST) / cf.PWM2RPM_SCALE
    # Desired attitude: body z along the thrust vector, body x towards the target yaw.
    fn = math.sqrt(fx * fx + fy * fy + fz * fz)
    if fn < 1e-9:
        zx, zy, zz = 0.0, 0.0, 1.0
    else:
        zx, zy, zz = fx / fn, fy / fn, fz / fn
    cx, cy = math.cos(tyaw), math.sin(tyaw)
    yx, yy, yz = zy * 0.0 - zz * cy, zz * cx - zx * 0.0, zx * cy - zy * cx
    yn = math.sqrt(yx * yx + yy * yy + yz * yz)
    yx, yy, yz = yx / yn, yy / yn, yz / yn
    xx, xy, xz = yy * zz - yz * zy, yz * zx - yx * zz, yx * zy - yy * zx
    # M = Rd^T R - R^T Rd (antisymmetric); rot_e = vee(M). Rd columns are x, y, z axes.
    # (Rd^T R)[a,b] = sum_k Rd[k,a] R[k,b]
    d0 = (xx, yx, zx)
    d1 = (xy, yy, zy)
    d2 = (xz, yz, zz)
    # A[a][b] = sum_k Rd[k][a] * R[k][b], with Rd[k] = d_k and R[k][b] = R[3k+b]
    a21 = d0[2] * R[1] + d1[2] * R[4] + d2[2] * R[7]
    a12 = d0[1] * R[2] + d1[1] * R[5] + d2[1] * R[8]
    a02 = d0[0] * R[2] + d1[0] * R[5] + d2[0] * R[8]
    a20 = d0[2] * R[0] + d1[2] * R[3] + d2[2] * R[6]
    a10 = d0[1] * R[0] + d1[1] * R[3] + d2[1] * R[6]
    a01 = d0[0] * R[1] + d1[0] * R[4] + d2[0] * R[7]
    rex, rey, rez = a21 - a12, a02 - a20, a10 - a01
    irx = min(max(irx - rex * dt, -P.att_int_rp), P.att_int_rp)
    iry = min(max(iry - rey * dt, -P.att_int_rp), P.att_int_rp)
    irz = min(max(irz - rez * dt, -P.att_int_yaw), P.att_int_yaw)
    lim = P.torque_limit
    # Target body rates are zero, so D acts on -omega.
    tqx = min(max(-P.att_p_x * rex - P.att_d_x * wx + P.att_i_x * irx, -lim), lim)
    tqy = min(max(-P.att_p_y * rey - P.att_d_y * wy + P.att_i_y * iry, -lim), lim)
    tqz = min(max(-P.att_p_z * rez - P.att_d_z * wz + P.att_i_z * irz, -lim), lim)
    p0 = thrust_pwm - 0.5 * tqx - 0.5 * tqy - tqz
    p1 = thrust_pwm - 0.5 * tqx + 0.5 * tqy + tqz
    p2 = thrust_pwm + 0.5 * tqx + 0.5 * tqy - tqz
    p3 = thrust_pwm + 0.5 * tqx - 0.5 * tqy + tqz
    k, c, lo, hi = cf.PWM2RPM_SCALE, cf.PWM2RPM_CONST, cf.MIN_PWM, cf.MAX_PWM
    return (
        k * min(max(p0, lo), hi) + c, k * min(max(p1, lo), hi) + c,
        k * min(max(p2, lo), hi) + c, k * min(max(p3, lo), hi) + c,
        ix, iy, iz, irx, iry, irz,
    )  # fmt: skip


@njit(cache=True, error_model="numpy")
def _rotor_height(cu, cv, cw, pz, m00, m01, m10, m11, m20, m21, r20, r21, sx, sy, half, hmin):
    """Height [m] of the rotor at body (sx, sy) above what is under it: pad top or floor."""
    ru = cu + m00 * sx + m01 * sy
    rv = cv + m10 * sx + m11 * sy
    rw = cw + m20 * sx + m21 * sy
    if abs(ru) <= half and abs(rv) <= half and rw >= 0.0:
        return max(rw, hmin)
    return max(pz + r20 * sx + r21 * sy, hmin)


@njit(cache=True, error_model="numpy")
def _advance(
    lo, hi, n_substeps, use_pid, target, target_yaw, rpm_cmd, pos, quat, vel, omega, int_pos, int_rot, rpm,
    mass, kf, km, pad_pos, pad_vel, pad_rot, ext_force, jet_origin_pad, jet_dir_pad, jet_rpm,
    status, crash_code, motors_on, dwell_s, t_s, td_pos, td_rel_vel, td_tilt, td_offset,
    td_time, wind_out, P,
):  # fmt: skip
    """Advance drones ``lo..hi-1`` by ``n_substeps`` physics steps (one compiled loop, no calls on arrays)."""
    for i in range(lo, hi):
        for _ in range(n_substeps):
            dt = P.dt_s
            px, py, pz = pos[i, 0], pos[i, 1], pos[i, 2]
            vx, vy, vz = vel[i, 0], vel[i, 1], vel[i, 2]
            wx, wy, wz = omega[i, 0], omega[i, 1], omega[i, 2]
            R = quat_to_rot(quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3])

            # --- rotors -------------------------------------------------------------------------
            if motors_on[i]:
                if use_pid:
                    out = pid_rpm(target[i, 0], target[i, 1], target[i, 2], target_yaw[i], px, py, pz,
                                  vx, vy, vz, R, wx, wy, wz, int_pos[i, 0], int_pos[i, 1], int_pos[i, 2],
                                  int_rot[i, 0], int_rot[i, 1], int_rot[i, 2], P)  # fmt: skip
                    rpm[i, 0], rpm[i, 1], rpm[i, 2], rpm[i, 3] = out[0], out[1], out[2], out[3]
                    int_pos[i, 0], int_pos[i, 1], int_pos[i, 2] = out[4], out[5], out[6]
                    int_rot[i, 0], int_rot[i, 1], int_rot[i, 2] = out[7], out[8], out[9]
                else:
                    for k in range(4):
                        rpm[i, k] = rpm_cmd[i, k]
            else:
                for k in range(4):
                    rpm[i, k] = 0.0
            r0, r1, r2, r3 = rpm[i, 0], rpm[i, 1], rpm[i, 2], rpm[i, 3]
            f0, f1, f2, f3 = kf[i] * r0 * r0, kf[i] * r1 * r1, kf[i] * r2 * r2, kf[i] * r3 * r3

            # Ground effect per rotor, from whatever surface is under it (only when not upside down).
            a = P.rotor_xy_m
            if R[8] > 0.0:
                half = P.pad_half_m
                ge_k = P.ge_coeff * (P.prop_radius_m / 4.0) ** 2
                hmin = P.ge_h_clip_m
                # rotor offsets (body): 0 (+a,-a), 1 (-a,-a), 2 (-a,+a), 3 (+a,+a)
                # Pad-frame coordinates of the centre (cu, cv, cw) and of body x, y axes (M = Rp^T R).
                qx_, qy_, qz_ = px - pad_pos[i, 0], py - pad_pos[i, 1], pz - pad_pos[i, 2]
                cu = pad_rot[i, 0, 0] * qx_ + pad_rot[i, 1, 0] * qy_ + pad_rot[i, 2, 0] * qz_
                cv = pad_rot[i, 0, 1] * qx_ + pad_rot[i, 1, 1] * qy_ + pad_rot[i, 2, 1] * qz_
                cw = pad_rot[i, 0, 2] * qx_ + pad_rot[i, 1, 2] * qy_ + pad_rot[i, 2, 2] * qz_
                m00 = pad_rot[i, 0, 0] * R[0] + pad_rot[i, 1, 0] * R[3] + pad_rot[i, 2, 0] * R[6]
                m01 = pad_rot[i, 0, 0] * R[1] + pad_rot[i, 1, 0] * R[4] + pad_rot[i, 2, 0] * R[7]
                m10 = pad_rot[i, 0, 1] * R[0] + pad_rot[i, 1, 1] * R[3] + pad_rot[i, 2, 1] * R[6]
                m11 = pad_rot[i, 0, 1] * R[1] + pad_rot[i, 1, 1] * R[4] + pad_rot[i, 2, 1] * R[7]
                m20 = pad_rot[i, 0, 2] * R[0] + pad_rot[i, 1, 2] * R[3] + pad_rot[i, 2, 2] * R[6]
                m21 = pad_rot[i, 0, 2] * R[1] + pad_rot[i, 1, 2] * R[4] + pad_rot[i, 2, 2] * R[7]
                # rotor offsets in the body frame: 0 (+a,-a), 1 (-a,-a), 2 (-a,+a), 3 (+a,+a)
                h0 = _rotor_height(cu, cv, cw, pz, m00, m01, m10, m11, m20, m21, R[6], R[7], a, -a, half, hmin)
                h1 = _rotor_height(cu, cv, cw, pz, m00, m01, m10, m11, m20, m21, R[6], R[7], -a, -a, half, hmin)
                h2 = _rotor_height(cu, cv, cw, pz, m00, m01, m10, m11, m20, m21, R[6], R[7], -a, a, half, hmin)
                h3 = _rotor_height(cu, cv, cw, pz, m00, m01, m10, m11, m20, m21, R[6], R[7], a, a, half, hmin)
                f0 += f0 * ge_k / (h0 * h0)
                f1 += f1 * ge_k / (h1 * h1)
                f2 += f2 * ge_k / (h2 * h2)
                f3 += f3 * ge_k / (h3 * h3)
            thrust = f0 + f1 + f2 + f3
            tau_x = (-f0 - f1 + f2 + f3) * a
            tau_y = (-f0 + f1 + f2 - f3) * a
            tau_z = km[i] * (-r0 * r0 + r1 * r1 - r2 * r2 + r3 * r3)

            # Drag: -coeff * sum(rotor rad/s) * v, in the body frame.
            spin = (r0 + r1 + r2 + r3) * (2.0 * math.pi / 60.0)
            bvx = R[0] * vx + R[3] * vy + R[6] * vz
            bvy = R[1] * vx + R[4] * vy + R[7] * vz
            bvz = R[2] * vx + R[5] * vy + R[8] * vz
            dbx, dby, dbz = -P.drag_xy * spin * bvx, -P.drag_xy * spin * bvy, -P.drag_z * spin * bvz

            # Wind: the per-step external force plus the impeller jet that rides on the pad.
            wfx, wfy, wfz = ext_force[i, 0], ext_force[i, 1], ext_force[i, 2]
            if jet_rpm[i] > 0.0:
                jo0, jo1, jo2 = jet_origin_pad[i, 0], jet_origin_pad[i, 1], jet_origin_pad[i, 2]
                jd0, jd1, jd2 = jet_dir_pad[i, 0], jet_dir_pad[i, 1], jet_dir_pad[i, 2]
                ox = pad_pos[i, 0] + pad_rot[i, 0, 0] * jo0 + pad_rot[i, 0, 1] * jo1 + pad_rot[i, 0, 2] * jo2
                oy = pad_pos[i, 1] + pad_rot[i, 1, 0] * jo0 + pad_rot[i, 1, 1] * jo1 + pad_rot[i, 1, 2] * jo2
                oz = pad_pos[i, 2] + pad_rot[i, 2, 0] * jo0 + pad_rot[i, 2, 1] * jo1 + pad_rot[i, 2, 2] * jo2
                ddx = pad_rot[i, 0, 0] * jd0 + pad_rot[i, 0, 1] * jd1 + pad_rot[i, 0, 2] * jd2
                ddy = pad_rot[i, 1, 0] * jd0 + pad_rot[i, 1, 1] * jd1 + pad_rot[i, 1, 2] * jd2
                ddz = pad_rot[i, 2, 0] * jd0 + pad_rot[i, 2, 1] * jd1 + pad_rot[i, 2, 2] * jd2
                jx, jy, jz = jet_force(
                    px, py, pz, ox, oy, oz, ddx, ddy, ddz, jet_rpm[i],
                    P.jet_force_ref_n, P.jet_rpm_ref, P.jet_nozzle_radius_m, P.jet_spread,
                )  # fmt: skip
                wfx += jx
                wfy += jy
                wfz += jz
            wind_out[i, 0], wind_out[i, 1], wind_out[i, 2] = wfx, wfy, wfz

            # --- integrate (semi-implicit Euler) ------------------------------------------------
            m = mass[i]
            fbx, fby, fbz = dbx, dby, dbz + thrust
            ax = (R[0] * fbx + R[1] * fby + R[2] * fbz + wfx) / m
            ay = (R[3] * fbx + R[4] * fby + R[5] * fbz + wfy) / m
            az = (R[6] * fbx + R[7] * fby + R[8] * fbz + wfz) / m - P.g
            vx += ax * dt
            vy += ay * dt
            vz += az * dt
            px += vx * dt
            py += vy * dt
            pz += vz * dt
            # Euler's equations in the body frame: J w' = tau - w x (J w).
            jx_, jy_, jz_ = P.jxx * wx, P.jyy * wy, P.jzz * wz
            wx += (tau_x - (wy * jz_ - wz * jy_)) / P.jxx * dt
            wy += (tau_y - (wz * jx_ - wx * jz_)) / P.jyy * dt
            wz += (tau_z - (wx * jy_ - wy * jx_)) / P.jzz * dt
            # q <- q (x) exp(w dt / 2): body rates multiply on the right.
            qx, qy, qz, qw = quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3]
            wn = math.sqrt(wx * wx + wy * wy + wz * wz)
            ang = 0.5 * wn * dt
            if wn > 1e-12:
                s = math.sin(ang) / wn
                ex, ey, ez, ew = wx * s, wy * s, wz * s, math.cos(ang)
                qx, qy, qz, qw = (
                    qw * ex + qx * ew + qy * ez - qz * ey,
                    qw * ey - qx * ez + qy * ew + qz * ex,
                    qw * ez + qx * ey - qy * ex + qz * ew,
                    qw * ew - qx * ex - qy * ey - qz * ez,
                )
                qn = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
                qx, qy, qz, qw = qx / qn, qy / qn, qz / qn, qw / qn
            R = quat_to_rot(qx, qy, qz, qw)

            # --- pad: move it, then resolve contact in its frame ---------------------------------
            pvx, pvy, pvz = pad_vel[i, 0], pad_vel[i, 1], pad_vel[i, 2]
            pad_pos[i, 0] += pvx * dt
            pad_pos[i, 1] += pvy * dt
            pad_pos[i, 2] += pvz * dt
            half = P.pad_half_m
            rad = P.drone_radius_m
            hh = 0.5 * P.drone_height_m
            nx, ny, nz = pad_rot[i, 0, 2], pad_rot[i, 1, 2], pad_rot[i, 2, 2]
            dx, dy, dz = px - pad_pos[i, 0], py - pad_pos[i, 1], pz - pad_pos[i, 2]
            u = pad_rot[i, 0, 0] * dx + pad_rot[i, 1, 0] * dy + pad_rot[i, 2, 0] * dz
            v = pad_rot[i, 0, 1] * dx + pad_rot[i, 1, 1] * dy + pad_rot[i, 2, 1] * dz
            w = nx * dx + ny * dy + nz * dz
            # How far the body's lowest point lies below its centre, along the pad normal.
            cos_pad = min(1.0, abs(R[2] * nx + R[5] * ny + R[8] * nz))
            below = hh * cos_pad + rad * math.sqrt(max(0.0, 1.0 - cos_pad * cos_pad))
            st = status[i]
            on_top = False
            if abs(u) <= half and abs(v) <= half and w < below and w > -P.pad_height_m:
                # Resting or arriving on the pad top: project out, keep only tangential relative motion.
                on_top = True
                pen = below - w
                px += nx * pen
                py += ny * pen
                pz += nz * pen
                rvx, rvy, rvz = vx - pvx, vy - pvy, vz - pvz
                vn = rvx * nx + rvy * ny + rvz * nz
                if st == FLYING:
                    tilt = math.acos(cos_pad)
                    td_pos[i, 0], td_pos[i, 1], td_pos[i, 2] = u, v, w
                    td_rel_vel[i, 0], td_rel_vel[i, 1], td_rel_vel[i, 2] = rvx, rvy, rvz
                    td_tilt[i] = tilt
                    td_offset[i] = math.sqrt(u * u + v * v)
                    td_time[i] = t_s[i] + dt
                    speed = math.sqrt(rvx * rvx + rvy * rvy + rvz * rvz)
                    if P.cut_motors > 0.0:  # as the real flight does: touchdown cuts the motors
                        motors_on[i] = False
                    if speed > P.land_max_speed_mps or tilt > P.land_max_tilt_rad:
                        st = CRASHED
                        crash_code[i] = CRASH_HARD_LANDING
                    else:
                        st = LANDED
                        dwell_s[i] = 0.0
                if vn < 0.0:
                    rvx, rvy, rvz = rvx - vn * nx, rvy - vn * ny, rvz - vn * nz
                # Coulomb friction with the pad slows the tangential slip by mu*g per second.
                slip = math.sqrt(rvx * rvx + rvy * rvy + rvz * rvz)
                if slip > 0.0:
                    keep = max(0.0, slip - P.friction_mu * P.g * dt) / slip
                    rvx, rvy, rvz = rvx * keep, rvy * keep, rvz * keep
                vx, vy, vz = pvx + rvx, pvy + rvy, pvz + rvz
                wx, wy, wz = 0.0, 0.0, 0.0
            elif abs(u) < half + rad and abs(v) < half + rad and w < below and w > -P.pad_height_m - below:
                # Against a side of the pad block: push out through the nearest side.
                if abs(u) - half > abs(v) - half:
                    push = (half + rad - abs(u)) * (1.0 if u >= 0 else -1.0)
                    sx, sy, sz = pad_rot[i, 0, 0], pad_rot[i, 1, 0], pad_rot[i, 2, 0]
                else:
                    push = (half + rad - abs(v)) * (1.0 if v >= 0 else -1.0)
                    sx, sy, sz = pad_rot[i, 0, 1], pad_rot[i, 1, 1], pad_rot[i, 2, 1]
                px += sx * push
                py += sy * push
                pz += sz * push
                rv = (vx - pvx) * sx + (vy - pvy) * sy + (vz - pvz) * sz
                if rv * push < 0.0:
                    vx, vy, vz = vx - rv * sx, vy - rv * sy, vz - rv * sz
                if st == FLYING or st == LANDED:
                    st = CRASHED
                    crash_code[i] = CRASH_PAD_SIDE
                    if P.cut_motors > 0.0:
                        motors_on[i] = False
            # Floor.
            floor_below = hh * abs(R[8]) + rad * math.sqrt(max(0.0, 1.0 - R[8] * R[8]))
            if pz < floor_below:
                pz = floor_below
                if vz < 0.0:
                    vz = 0.0
                sp = math.sqrt(vx * vx + vy * vy)
                if sp > 0.0:
                    keep = max(0.0, sp - P.friction_mu * P.g * dt) / sp
                    vx, vy = vx * keep, vy * keep
                wx, wy, wz = 0.0, 0.0, 0.0
                if st == FLYING or st == LANDED:
                    st = CRASHED
                    crash_code[i] = CRASH_FLOOR
                    if P.cut_motors > 0.0:
                        motors_on[i] = False

            # --- landing bookkeeping -------------------------------------------------------------
            if st == FLYING:
                if R[8] < P.crash_tilt_cos:
                    st = CRASHED
                    crash_code[i] = CRASH_TILT
                    if P.cut_motors > 0.0:
                        motors_on[i] = False
                elif abs(px) > P.arena_x or abs(py) > P.arena_y or pz > P.arena_z:
                    st = CRASHED
                    crash_code[i] = CRASH_ARENA
                    if P.cut_motors > 0.0:
                        motors_on[i] = False
            elif st == LANDED:
                if not on_top and w > below + 0.01 or abs(u) > half or abs(v) > half:
                    st = CRASHED
                    crash_code[i] = CRASH_SLID_OFF
                else:
                    dwell_s[i] += dt
                    if dwell_s[i] >= P.land_dwell_s:
                        st = SUCCESS
            status[i] = st

            pos[i, 0], pos[i, 1], pos[i, 2] = px, py, pz
            vel[i, 0], vel[i, 1], vel[i, 2] = vx, vy, vz
            omega[i, 0], omega[i, 1], omega[i, 2] = wx, wy, wz
            quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3] = qx, qy, qz, qw
            t_s[i] += dt


@njit(cache=True, parallel=True, error_model="numpy")
def _parallel_kernel(
    n_chunks, n_substeps, use_pid, target, target_yaw, rpm_cmd, pos, quat, vel, omega, int_pos,
    int_rot, rpm, mass, kf, km, pad_pos, pad_vel, pad_rot, ext_force, jet_origin_pad,
    jet_dir_pad, jet_rpm, status, crash_code, motors_on, dwell_s, t_s, td_pos, td_rel_vel,
    td_tilt, td_offset, td_time, wind_out, P,
):  # fmt: skip
    n = pos.shape[0]
    for c in prange(n_chunks):
        _advance(
            c * n // n_chunks, (c + 1) * n // n_chunks, n_substeps, use_pid, target, target_yaw,
            rpm_cmd, pos, quat, vel, omega, int_pos, int_rot, rpm, mass, kf, km, pad_pos, pad_vel,
            pad_rot, ext_force, jet_origin_pad, jet_dir_pad, jet_rpm, status, crash_code, motors_on,
            dwell_s, t_s, td_pos, td_rel_vel, td_tilt, td_offset, td_time, wind_out, P,
        )  # fmt: skip


# Below this many drones thread start-up costs more than it saves (measured on 2 cores).
PARALLEL_MIN_DRONES = 256


def step_drones(n_substeps: int, use_pid: bool, *arrays: np.ndarray, params: KernelParams) -> None:
    """Advance every drone ``n_substeps`` physics steps in place (see :class:`World` for the arrays)."""
    n = arrays[3].shape[0]
    if n >= PARALLEL_MIN_DRONES:
        _parallel_kernel(4 * numba.get_num_threads(), n_substeps, use_pid, *arrays, params)
    else:
        _advance(0, n, n_substeps, use_pid, *arrays, params)


def set_threads(n: int) -> None:
    """Number of threads the parallel kernel may use."""
    numba.set_num_threads(max(1, min(n, numba.config.NUMBA_NUM_THREADS)))
