"""Rigid-body dynamics and aerodynamics of the cf2x: rotor forces, ground effect, drag, jet, Euler step.

Scalar functions compiled with numba, called per drone from the kernel in
:mod:`tornadodrone.env.physics` (and the jet from :mod:`tornadodrone.env.bullet`). Rotation
matrices are row-major 9-tuples ``R`` (body -> world) and ``Rp`` (pad -> world); ``R[8]`` is
the cosine of the tilt. They take scalars and tuples, never arrays: every array argument of a
compiled call costs reference counting per call, which per physics step would halve the speed.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, inline="always", error_model="numpy")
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


@njit(cache=True, inline="always", error_model="numpy")
def jet_force(
    px: float, py: float, pz: float,
    ox: float, oy: float, oz: float,
    dx: float, dy: float, dz: float,
    rpm: float, force_ref_n: float, rpm_ref: float, nozzle_radius_m: float, spread: float,
):  # fmt: skip
    """Force [N, world] of an impeller jet on a drone at ``p``.

    Axisymmetric turbulent jet from nozzle ``o`` along unit ``d``: half-width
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


@njit(cache=True, inline="always", error_model="numpy")
def _rotor_height(cu, cv, cw, pz, m00, m01, m10, m11, m20, m21, r20, r21, sx, sy, half, hmin):
    """Height [m] of the rotor at body (sx, sy) above what is under it: pad top or floor."""
    ru = cu + m00 * sx + m01 * sy
    rv = cv + m10 * sx + m11 * sy
    rw = cw + m20 * sx + m21 * sy
    if abs(ru) <= half and abs(rv) <= half and rw >= 0.0:
        return max(rw, hmin)
    return max(pz + r20 * sx + r21 * sy, hmin)


@njit(cache=True, inline="always", error_model="numpy")
def _ground_effect(f0, f1, f2, f3, px, py, pz, R, pad_pos, Rp, half, P):
    """Rotor forces [N] raised by the ground effect of whatever surface lies under each rotor.

    ``pad_pos`` [m, world] 3-tuple and ``Rp`` pad -> world (row-major 9-tuple) are this drone's pad.
    """
    a = P.rotor_xy_m
    ge_k = P.ge_coeff * (P.prop_radius_m / 4.0) ** 2
    hmin = P.ge_h_clip_m
    # Pad-frame coordinates of the centre (cu, cv, cw) and of body x, y axes (M = Rp^T R).
    qx_, qy_, qz_ = px - pad_pos[0], py - pad_pos[1], pz - pad_pos[2]
    cu = Rp[0] * qx_ + Rp[3] * qy_ + Rp[6] * qz_
    cv = Rp[1] * qx_ + Rp[4] * qy_ + Rp[7] * qz_
    cw = Rp[2] * qx_ + Rp[5] * qy_ + Rp[8] * qz_
    m00 = Rp[0] * R[0] + Rp[3] * R[3] + Rp[6] * R[6]
    m01 = Rp[0] * R[1] + Rp[3] * R[4] + Rp[6] * R[7]
    m10 = Rp[1] * R[0] + Rp[4] * R[3] + Rp[7] * R[6]
    m11 = Rp[1] * R[1] + Rp[4] * R[4] + Rp[7] * R[7]
    m20 = Rp[2] * R[0] + Rp[5] * R[3] + Rp[8] * R[6]
    m21 = Rp[2] * R[1] + Rp[5] * R[4] + Rp[8] * R[7]
    # rotor offsets in the body frame: 0 (+a,-a), 1 (-a,-a), 2 (-a,+a), 3 (+a,+a)
    h0 = _rotor_height(cu, cv, cw, pz, m00, m01, m10, m11, m20, m21, R[6], R[7], a, -a, half, hmin)
    h1 = _rotor_height(cu, cv, cw, pz, m00, m01, m10, m11, m20, m21, R[6], R[7], -a, -a, half, hmin)
    h2 = _rotor_height(cu, cv, cw, pz, m00, m01, m10, m11, m20, m21, R[6], R[7], -a, a, half, hmin)
    h3 = _rotor_height(cu, cv, cw, pz, m00, m01, m10, m11, m20, m21, R[6], R[7], a, a, half, hmin)
    f0 += f0 * ge_k / (h0 * h0)
    f1 += f1 * ge_k / (h1 * h1)
    f2 += f2 * ge_k / (h2 * h2)
    f3 += f3 * ge_k / (h3 * h3)
    return f0, f1, f2, f3


@njit(cache=True, inline="always", error_model="numpy")
def rotor_wrench(r0, r1, r2, r3, kf, km, px, py, pz, R, pad_pos, Rp, half, P):
    """Collective thrust [N, body z] and torques [N m, body] of rotors at ``r*`` [rpm].

    The ground effect applies only while the drone is not upside down (``R[8] > 0``).
    """
    f0, f1, f2, f3 = kf * r0 * r0, kf * r1 * r1, kf * r2 * r2, kf * r3 * r3
    if R[8] > 0.0:
        f0, f1, f2, f3 = _ground_effect(f0, f1, f2, f3, px, py, pz, R, pad_pos, Rp, half, P)
    a = P.rotor_xy_m
    thrust = f0 + f1 + f2 + f3
    tau_x = (-f0 - f1 + f2 + f3) * a
    tau_y = (-f0 + f1 + f2 - f3) * a
    tau_z = km * (-r0 * r0 + r1 * r1 - r2 * r2 + r3 * r3)
    return thrust, tau_x, tau_y, tau_z


@njit(cache=True, inline="always", error_model="numpy")
def body_drag(r0, r1, r2, r3, vx, vy, vz, R, P):
    """Drag [N, body]: -coeff * sum(rotor rad/s) * v, with v [m/s, world] taken to the body frame."""
    spin = (r0 + r1 + r2 + r3) * (2.0 * math.pi / 60.0)
    bvx = R[0] * vx + R[3] * vy + R[6] * vz
    bvy = R[1] * vx + R[4] * vy + R[7] * vz
    bvz = R[2] * vx + R[5] * vy + R[8] * vz
    return -P.drag_xy * spin * bvx, -P.drag_xy * spin * bvy, -P.drag_z * spin * bvz


@njit(cache=True, inline="always", error_model="numpy")
def pad_jet_force(px, py, pz, pad_pos, Rp, jet_origin, jet_dir, jet_rpm, P):
    """Force [N, world] of the jet with nozzle ``jet_origin`` and axis ``jet_dir`` (pad frame, 3-tuples)."""
    jo0, jo1, jo2 = jet_origin[0], jet_origin[1], jet_origin[2]
    jd0, jd1, jd2 = jet_dir[0], jet_dir[1], jet_dir[2]
    ox = pad_pos[0] + Rp[0] * jo0 + Rp[1] * jo1 + Rp[2] * jo2
    oy = pad_pos[1] + Rp[3] * jo0 + Rp[4] * jo1 + Rp[5] * jo2
    oz = pad_pos[2] + Rp[6] * jo0 + Rp[7] * jo1 + Rp[8] * jo2
    ddx = Rp[0] * jd0 + Rp[1] * jd1 + Rp[2] * jd2
    ddy = Rp[3] * jd0 + Rp[4] * jd1 + Rp[5] * jd2
    ddz = Rp[6] * jd0 + Rp[7] * jd1 + Rp[8] * jd2
    return jet_force(
        px, py, pz, ox, oy, oz, ddx, ddy, ddz, jet_rpm,
        P.jet_force_ref_n, P.jet_rpm_ref, P.jet_nozzle_radius_m, P.jet_spread,
    )  # fmt: skip


@njit(cache=True, inline="always", error_model="numpy")
def integrate_translation(px, py, pz, vx, vy, vz, R, fbx, fby, fbz, wfx, wfy, wfz, m, P):
    """Semi-implicit Euler of the centre: body force ``fb`` [N, body], world force ``wf`` [N], mass ``m`` [kg]."""
    dt = P.dt_s
    ax = (R[0] * fbx + R[1] * fby + R[2] * fbz + wfx) / m
    ay = (R[3] * fbx + R[4] * fby + R[5] * fbz + wfy) / m
    az = (R[6] * fbx + R[7] * fby + R[8] * fbz + wfz) / m - P.g
    vx += ax * dt
    vy += ay * dt
    vz += az * dt
    px += vx * dt
    py += vy * dt
    pz += vz * dt
    return px, py, pz, vx, vy, vz


@njit(cache=True, inline="always", error_model="numpy")
def integrate_rotation(qx, qy, qz, qw, wx, wy, wz, tau_x, tau_y, tau_z, P):
    """Euler's equations ``J w' = tau - w x (J w)`` in the body frame, then ``q <- q (x) exp(w dt / 2)``."""
    dt = P.dt_s
    jx_, jy_, jz_ = P.jxx * wx, P.jyy * wy, P.jzz * wz
    wx += (tau_x - (wy * jz_ - wz * jy_)) / P.jxx * dt
    wy += (tau_y - (wz * jx_ - wx * jz_)) / P.jyy * dt
    wz += (tau_z - (wx * jy_ - wy * jx_)) / P.jzz * dt
    wn = math.sqrt(wx * wx + wy * wy + wz * wz)
    ang = 0.5 * wn * dt
    if wn > 1e-12:
        s = math.sin(ang) / wn
        ex, ey, ez, ew = wx * s, wy * s, wz * s, math.cos(ang)
        # Body rates multiply on the right.
        qx, qy, qz, qw = (
            qw * ex + qx * ew + qy * ez - qz * ey,
            qw * ey - qx * ez + qy * ew + qz * ex,
            qw * ez + qx * ey - qy * ex + qz * ew,
            qw * ew - qx * ex - qy * ey - qz * ez,
        )
        qn = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        qx, qy, qz, qw = qx / qn, qy / qn, qz / qn, qw / qn
    return qx, qy, qz, qw, wx, wy, wz
