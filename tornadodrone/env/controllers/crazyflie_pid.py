# ruff: noqa: E501  (the constants table below is wider than a code line)
"""The Crazyflie firmware's default PID cascade (``controllerPid``), compiled with numba.

Our own re-implementation, written from the numbers and the structure of bitcraze's
crazyflie-firmware (the files named in the table below); no firmware code is carried over.
It runs the way the firmware's stabilizer runs it: one call per 1 kHz stabilizer tick, and the
tick counter decides which loops execute (``tick % (1000 / rate) == 0``, the firmware's
``RATE_DO_EXECUTE``):

* every tick: the gyro's 2-pole low-pass filter (80 Hz at 1 kHz, the IMU driver's), the power
  distribution and the motor mapping;
* 500 Hz (even ticks): the yaw setpoint, the attitude PID (deg -> deg/s) and the attitude-rate
  PID (deg/s -> int16 roll/pitch/yaw commands);
* 100 Hz (every 10th tick, between the yaw setpoint and the attitude loop, as in
  ``controller_pid.c``): the position PID (m -> m/s, body-yaw frame for x/y) and the velocity
  PID (m/s -> roll/pitch in deg and a thrust command in 0..65535 counts).

Conventions at the edge. Inputs are SI in our world frame: position [m, world], velocity
[m/s, world], quaternion scalar-last ``[qx, qy, qz, qw]`` body -> world, body rates
[rad/s, body], target yaw [rad]. Inside, everything is in the firmware's units: degrees,
degrees per second, and the firmware's *legacy* pitch sign (state pitch = minus the ZYX Euler
pitch, i.e. positive nose up; the rate loop sees ``-gyro.y`` for the same reason). Outputs are
the four rotor speeds [rpm] of our rotor model ``thrust_i = kf * rpm_i^2``, rotor ``i`` being
the firmware's motor ``M(i+1)``: 0 front-right (+x, -y), 1 back-right (-x, -y), 2 back-left
(-x, +y), 3 front-left (+x, +y) -- the order of :mod:`tornadodrone.env.physics`, whose yaw
torque sign (rotors 0 and 2 push yaw negative) matches the firmware mixer's.

Motor mapping (cf2, ``motors.c`` with battery compensation on): a motor command ``c`` in
0..65535 asks for a rotor thrust ``c / 65535 * THRUST_MAX``; below ``THRUST_MIN`` the motor is
off; otherwise the motor voltage that gives that thrust (inverse of the cubic
``thrust(V) = VMOTOR2THRUST0 + ... + VMOTOR2THRUST3 V^3``) over the battery voltage is the PWM
ratio. The power distribution then caps the largest PWM at 65535, lowering all four by the same
amount. The rotor produces ``thrust(V_bat * pwm / 65535)`` and we convert that to rpm with the
nominal ``kf``. Uncapped, the battery voltage cancels and rotor thrust is linear in ``c``.

What is not modelled here: the state estimator (the caller passes the measured, or true,
position, velocity, attitude and rates; the firmware would pass its Kalman estimate), the
firmware's float32 arithmetic (we use float64), the integer PWM while no motor saturates
(below 2e-5 of full scale), and the motor's own dynamics.

Constants (defaults of :func:`default_params`; the same table is in the README, section
"The Crazyflie firmware PID (crazyflie-pid)"):

| constant | value | source (bitcraze/crazyflie-firmware) |
|---|---|---|
| stabilizer tick `RATE_MAIN_LOOP` | 1000 Hz | src/modules/interface/stabilizer_types.h |
| attitude and rate loops `ATTITUDE_RATE` | 500 Hz | src/modules/interface/stabilizer_types.h |
| position and velocity loops `POSITION_RATE` | 100 Hz | src/modules/interface/stabilizer_types.h |
| loop runs when `tick % (1000 / rate) == 0` (`RATE_DO_EXECUTE`) | -- | stabilizer_types.h; src/modules/src/stabilizer.c |
| position x, y: kp, ki, kd, kff | 2, 0, 0, 0 | platform_defaults_cf2.h `PID_POS_X_*`, `PID_POS_Y_*` |
| position z: kp, ki, kd, kff | 2, 0.5, 0, 0 | platform_defaults_cf2.h `PID_POS_Z_*` |
| velocity x, y: kp, ki, kd, kff [deg per m/s] | 25, 1, 0, 0 | platform_defaults_cf2.h `PID_VEL_X_*`, `PID_VEL_Y_*` |
| velocity z: kp, ki, kd, kff [1000 counts per m/s] | 25, 15, 0, 0 | platform_defaults_cf2.h `PID_VEL_Z_*` |
| position and velocity integral limit | 5000 (in effect none) | src/utils/interface/pid.h `DEFAULT_PID_INTEGRATION_LIMIT` |
| position-loop velocity limit x, y, z | 1.0 m/s | platform_defaults_cf2.h `PID_POS_VEL_{X,Y,Z}_MAX` |
| velocity limit overhead | 1.10 | src/modules/src/controller/position_controller_pid.c `velMaxOverhead` |
| z velocity limit floor | 0.5 m/s | position_controller_pid.c (`fmaxf(zVelMax, 0.5f)`) |
| roll and pitch limit | 20 deg | platform_defaults_cf2.h `PID_VEL_ROLL_MAX`, `PID_VEL_PITCH_MAX` |
| roll/pitch PID output overhead | 1.10 | position_controller_pid.c `rpLimitOverhead` |
| thrust base | 36000 counts | platform_defaults_cf2.h `PID_VEL_THRUST_BASE` |
| thrust minimum | 20000 counts | platform_defaults_cf2.h `PID_VEL_THRUST_MIN` |
| thrust scale | 1000 | position_controller_pid.c `thrustScale` |
| velocity z PID output limit | 32.767 | position_controller_pid.c (`UINT16_MAX / 2 / thrustScale`) |
| velocity-to-attitude signs | pitch = -PID(vx), roll = -PID(vy) | position_controller_pid.c |
| position/velocity D-term filter: on, cutoff | yes, 20 Hz at 100 Hz | src/platform/interface/platform_defaults.h `PID_{POS,VEL}_{XY,Z}_FILT_*` |
| attitude roll, pitch: kp, ki, kd, integral limit | 6, 3, 0, 20 | platform_defaults_cf2.h `PID_ROLL_*`, `PID_PITCH_*` |
| attitude yaw: kp, ki, kd, integral limit | 6, 1, 0.35, 360 | platform_defaults_cf2.h `PID_YAW_*` |
| rate roll, pitch: kp, ki, kd, integral limit | 250, 500, 2.5, 33.3 | platform_defaults_cf2.h `PID_ROLL_RATE_*`, `PID_PITCH_RATE_*` |
| rate yaw: kp, ki, kd, integral limit | 120, 16.7, 0, 166.7 | platform_defaults_cf2.h `PID_YAW_RATE_*` |
| attitude and rate PID output limit | none (0) | src/utils/interface/pid.h `DEFAULT_PID_OUTPUT_LIMIT` |
| attitude D filter: on, cutoff | no, 15 Hz | platform_defaults.h `ATTITUDE_LPF_*` |
| rate D filter: on, cutoff | no, 30 Hz | platform_defaults.h `ATTITUDE_RATE_LPF_ENABLE`, `ATTITUDE_*_RATE_LPF_CUTOFF_FREQ` |
| yaw max delta | 0 (off) | platform_defaults.h `YAW_MAX_DELTA` |
| rate outputs saturate to int16 | +-32767 | src/modules/src/controller/attitude_pid_controller.c `saturateSignedInt16` |
| rate loop pitch input; yaw command sign | -gyro.y; negated | src/modules/src/controller/controller_pid.c |
| PID: D on the measurement, yaw error wrapped to +-180 deg | -- | src/utils/src/pid.c |
| gyro 2-pole low-pass in front of the rate loop | 80 Hz at 1 kHz | src/hal/src/sensors_bmi088_bmp3xx.c `GYRO_LPF_CUTOFF_FREQ`; src/utils/src/filter.c `lpf2p*` |
| legacy mixer m1..m4 = T -+ r/2 +- p/2 +- yaw | -- | src/modules/src/power_distribution_quadrotor.c |
| PWM cap: lower all four by the excess over 65535; idle thrust | 0 | power_distribution_quadrotor.c |
| rotor thrust at full command `THRUST_MAX` | 0.12 N | platform_defaults_cf2.h (commit b6127943, 2025-11) |
| motor off below `THRUST_MIN` | 0.0128 N | platform_defaults_cf2.h (commit b6127943); src/drivers/src/motors.c |
| motor voltage to thrust cubic `VMOTOR2THRUST0..3` (legacy propellers) | -0.014830744918356092, 0.04724465241828281, -0.01847364358025878, 0.005960923942142 | platform_defaults_cf2.h |
| battery compensation: PWM = V(thrust) / V_bat | -- | src/drivers/src/motors.c `motorsCompensateBatteryVoltage` |
| battery voltage (ours; cancels until a motor saturates) | 3.8 V | our choice |
| kf, thrust per rpm^2 (our plant's nominal) | 3.16e-10 N/rpm^2 | tornadodrone/env/crazyflie.py |

The PID update follows ``src/utils/src/pid.c``: error = desired - measured (wrapped to +-180 deg
for yaw), P on the error, D on minus the change of the *measurement* (no derivative kick;
wrapped for yaw; optionally low-passed), I integrated then clamped to its limit (0 = none),
feed-forward ``kff * desired``, the sum clamped to the output limit (0 = none).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from tornadodrone.env import crazyflie as cf

# --------------------------------------------------------------------------- state layout
# One row of ``state`` (n, N_STATE) float64 per drone. Each PID owns 4 slots from
# ``4 * pid_id``: integral, previous measurement, and the two delay elements of its D filter.
PID_X, PID_Y, PID_Z, PID_VX, PID_VY, PID_VZ = 0, 1, 2, 3, 4, 5  # position [m] / velocity [m/s] loops
PID_ROLL, PID_PITCH, PID_YAW = 6, 7, 8  # attitude loops [deg]
PID_ROLL_RATE, PID_PITCH_RATE, PID_YAW_RATE = 9, 10, 11  # rate loops [deg/s]
N_PIDS = 12
INTEG, PREV, D1, D2 = 0, 1, 2, 3  # offsets within a PID's 4 slots
ATT_DES_ROLL = 48  # desired roll [deg], held between 100 Hz updates
ATT_DES_PITCH = 49  # desired pitch [deg, legacy sign: + nose up]
ATT_DES_YAW = 50  # desired yaw [deg]
ACTUATOR_THRUST = 51  # collective thrust command [counts, 0..65535], set at 100 Hz
CMD_ROLL = 52  # rate-loop outputs [int16 counts], set at 500 Hz, applied every tick
CMD_PITCH = 53
CMD_YAW = 54  # already negated as the mixer takes it
GYRO_LPF = 55  # 6 slots: the gyro filter's two delay elements for x, y, z [deg/s]
INITIALISED = 61  # 0 until the first tick resets the PIDs from the measured state
RATE_DES_ROLL = 62  # last desired body rates [deg/s] (logging)
RATE_DES_PITCH = 63
RATE_DES_YAW = 64
N_STATE = 65

# Setpoint modes of the position loop (the firmware's stab_mode_t for x/y/z).
MODE_ABS = 1  # position setpoint [m]
MODE_VELOCITY = 2  # velocity setpoint [m/s]

UINT16_MAX = 65535.0
INT16_MAX = 32767.0


class CrazyfliePidParams(NamedTuple):
    """Every constant of the cascade, as floats so numba passes them by value.

    Units are the firmware's: gains map m -> m/s (position), m/s -> deg (x/y velocity),
    m/s -> thrust/1000 counts (z velocity), deg -> deg/s (attitude), deg/s -> counts (rate).
    Filter coefficients are the 2-pole low-pass's ``(b0, b1, b2, a1, a2)``; see
    :func:`lpf2p_coeffs`. Sources in the module docstring.
    """

    main_hz: float
    attitude_hz: float
    position_hz: float
    pos_kp_xy: float
    pos_ki_xy: float
    pos_kd_xy: float
    pos_kff_xy: float
    pos_kp_z: float
    pos_ki_z: float
    pos_kd_z: float
    pos_kff_z: float
    vel_kp_xy: float
    vel_ki_xy: float
    vel_kd_xy: float
    vel_kff_xy: float
    vel_kp_z: float
    vel_ki_z: float
    vel_kd_z: float
    vel_kff_z: float
    posvel_ilimit: float
    vel_max_xy_mps: float
    vel_max_z_mps: float
    vel_max_overhead: float
    vel_z_floor_mps: float
    rp_limit_deg: float
    rp_limit_overhead: float
    thrust_base: float
    thrust_min: float
    thrust_scale: float
    posvel_filt_on: float
    posvel_b0: float
    posvel_b1: float
    posvel_b2: float
    posvel_a1: float
    posvel_a2: float
    att_kp_rp: float
    att_ki_rp: float
    att_kd_rp: float
    att_ilimit_rp: float
    att_kp_yaw: float
    att_ki_yaw: float
    att_kd_yaw: float
    att_ilimit_yaw: float
    att_filt_on: float
    att_b0: float
    att_b1: float
    att_b2: float
    att_a1: float
    att_a2: float
    rate_kp_rp: float
    rate_ki_rp: float
    rate_kd_rp: float
    rate_ilimit_rp: float
    rate_kp_yaw: float
    rate_ki_yaw: float
    rate_kd_yaw: float
    rate_ilimit_yaw: float
    rate_filt_on: float
    rate_b0: float
    rate_b1: float
    rate_b2: float
    rate_a1: float
    rate_a2: float
    yaw_max_delta_deg: float
    gyro_b0: float
    gyro_b1: float
    gyro_b2: float
    gyro_a1: float
    gyro_a2: float
    thrust_max_n: float
    thrust_min_n: float
    vm2t0: float
    vm2t1: float
    vm2t2: float
    vm2t3: float
    vbat_v: float
    idle_thrust: float
    kf: float


def lpf2p_coeffs(sample_hz: float, cutoff_hz: float) -> tuple[float, float, float, float, float]:
    """Coefficients ``(b0, b1, b2, a1, a2)`` of the firmware's 2-pole Butterworth low-pass.

    Bilinear transform with pre-warping, as ``lpf2pSetCutoffFreq`` in src/utils/src/filter.c.
    """
    ohm = math.tan(math.pi * cutoff_hz / sample_hz)
    c = 1.0 + 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm
    b0 = ohm * ohm / c
    return b0, 2.0 * b0, b0, 2.0 * (ohm * ohm - 1.0) / c, (1.0 - 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm) / c


def default_params(
    *,
    kf: float = cf.KF_N_PER_RPM2,
    vbat_v: float = 3.8,
    thrust_base: float = 36000.0,
    gyro_cutoff_hz: float = 80.0,
    main_hz: float = 1000.0,
) -> CrazyfliePidParams:
    """The firmware's default cascade for the cf2 platform (legacy propellers).

    Args:
        kf: rotor thrust constant [N/rpm^2] used to turn the motor thrust into rpm.
        vbat_v: battery voltage [V]; only matters once a motor's PWM saturates.
        thrust_base: hover thrust guess [counts] (firmware parameter ``posCtlPid.thrustBase``).
        gyro_cutoff_hz: gyro low-pass cutoff [Hz].
        main_hz: stabilizer tick [Hz], one call per physics step; a multiple of 500 (the
            firmware's 1000). The loops keep their rates (every ``main_hz / 500`` and
            ``main_hz / 100`` ticks); the gyro filter is designed at this rate.
    """
    if main_hz < 1000.0 or main_hz % 500.0:
        raise ValueError(f"crazyflie-pid needs a tick that is a multiple of 500 Hz and >= 1000 Hz, got {main_hz:g}")
    posvel = lpf2p_coeffs(100.0, 20.0)
    att = lpf2p_coeffs(500.0, 15.0)
    rate = lpf2p_coeffs(500.0, 30.0)
    gyro = lpf2p_coeffs(main_hz, gyro_cutoff_hz)
    return CrazyfliePidParams(
        float(main_hz), 500.0, 100.0,
        2.0, 0.0, 0.0, 0.0, 2.0, 0.5, 0.0, 0.0,
        25.0, 1.0, 0.0, 0.0, 25.0, 15.0, 0.0, 0.0,
        5000.0, 1.0, 1.0, 1.10, 0.5, 20.0, 1.10,
        thrust_base, 20000.0, 1000.0,
        1.0, *posvel,
        6.0, 3.0, 0.0, 20.0, 6.0, 1.0, 0.35, 360.0, 0.0, *att,
        250.0, 500.0, 2.5, 33.3, 120.0, 16.7, 0.0, 166.7, 0.0, *rate,
        0.0, *gyro,
        0.12, 0.0128,
        -0.014830744918356092, 0.04724465241828281, -0.01847364358025878, 0.005960923942142,
        vbat_v, 0.0, kf,
    )  # fmt: skip


def new_state(n: int) -> np.ndarray:
    """Controller state for ``n`` drones, (n, N_STATE) zeros: the first tick resets it.

    To restart drone ``i`` (a new episode), zero its row: its next tick resets every PID from
    the measured state, as the firmware does when the setpoint mode changes.
    """
    return np.zeros((n, N_STATE))


# --------------------------------------------------------------------------- building blocks
@njit(cache=True, error_model="numpy")
def lpf2p_apply(S, i, k, x, b0, b1, b2, a1, a2):
    """One sample ``x`` through the 2-pole low-pass whose delays are ``S[i, k]``, ``S[i, k+1]``."""
    d0 = x - S[i, k] * a1 - S[i, k + 1] * a2
    if not math.isfinite(d0):
        d0 = x
    y = d0 * b0 + S[i, k] * b1 + S[i, k + 1] * b2
    S[i, k + 1] = S[i, k]
    S[i, k] = d0
    return y


@njit(cache=True, error_model="numpy")
def _wrap180(a):
    if a > 180.0:
        return a - 360.0
    if a < -180.0:
        return a + 360.0
    return a


@njit(cache=True, error_model="numpy")
def cap_angle_deg(a):
    """Angle [deg] folded into [-180, 180]."""
    while a > 180.0:
        a -= 360.0
    while a < -180.0:
        a += 360.0
    return a


@njit(cache=True, error_model="numpy")
def pid_update(
    S, i, pid, desired, measured, kp, ki, kd, kff, ilimit, olimit, dt, is_yaw, filt_on, fb0, fb1, fb2, fa1, fa2
):
    """One update of PID ``pid`` of drone ``i`` (its state in ``S``); returns its output."""
    k = 4 * pid
    error = desired - measured
    delta = -(measured - S[i, k + PREV])
    if is_yaw:
        error = _wrap180(error)
        delta = _wrap180(delta)
    deriv = delta / dt
    if filt_on > 0.0:
        deriv = lpf2p_apply(S, i, k + D1, deriv, fb0, fb1, fb2, fa1, fa2)
    if math.isnan(deriv):
        deriv = 0.0
    integ = S[i, k + INTEG] + error * dt
    if ilimit != 0.0:
        integ = min(max(integ, -ilimit), ilimit)
    S[i, k + INTEG] = integ
    out = kp * error + kd * deriv + ki * integ + kff * desired
    if olimit != 0.0:
        out = min(max(out, -olimit), olimit)
    S[i, k + PREV] = measured
    return out


@njit(cache=True, error_model="numpy")
def _pid_reset(S, i, pid, measured):
    k = 4 * pid
    S[i, k + INTEG] = 0.0
    S[i, k + PREV] = measured
    S[i, k + D1] = 0.0
    S[i, k + D2] = 0.0


@njit(cache=True, error_model="numpy")
def saturate_int16(x):
    """The rate loop's output as the int16 the firmware stores: clamp to +-32767, truncate."""
    if x > INT16_MAX:
        return INT16_MAX
    if x < -INT16_MAX:
        return -INT16_MAX
    return float(int(x))


@njit(cache=True, error_model="numpy")
def firmware_euler_deg(qx, qy, qz, qw):
    """(roll, pitch, yaw) [deg] as the firmware's state reports them; pitch is + nose up (legacy)."""
    roll = math.atan2(2.0 * (qy * qz + qw * qx), qw * qw - qx * qx - qy * qy + qz * qz)
    s = -2.0 * (qx * qz - qw * qy)
    pitch = math.asin(min(max(s, -1.0), 1.0))
    yaw = math.atan2(2.0 * (qx * qy + qw * qz), qw * qw + qx * qx - qy * qy - qz * qz)
    return math.degrees(roll), -math.degrees(pitch), math.degrees(yaw)


@njit(cache=True, error_model="numpy")
def power_distribution(thrust, roll, pitch, yaw):
    """Legacy quadrotor mixer: commands [counts] -> uncapped motor commands m1..m4 [counts]."""
    r = float(int(roll / 2.0))
    p = float(int(pitch / 2.0))
    return (
        float(int(thrust - r + p + yaw)), float(int(thrust - r - p - yaw)),
        float(int(thrust + r - p + yaw)), float(int(thrust + r + p - yaw)),
    )  # fmt: skip


@njit(cache=True, error_model="numpy")
def motor_pwm(cmd, P):
    """Battery compensation: motor command [counts] -> PWM ratio [counts, uncapped], 0 = off."""
    if P.vbat_v < 2.0:
        return 0.0
    thrust = cmd / UINT16_MAX * P.thrust_max_n
    if thrust < P.thrust_min_n:
        return 0.0
    c0, c1, c2, c3 = P.vm2t0, P.vm2t1, P.vm2t2, P.vm2t3
    # The real root of c3 V^3 + c2 V^2 + c1 V + (c0 - thrust) = 0 (one, the cubic is monotonic).
    p = -c2 / (3.0 * c3)
    q = p * p * p + (c2 * c1 - 3.0 * c3 * (c0 - thrust)) / (6.0 * c3 * c3)
    r = c1 / (3.0 * c3)
    s = r - p * p
    qrp = math.sqrt(q * q + s * s * s)
    volts = np.cbrt(q + qrp) + np.cbrt(q - qrp) + p
    return float(int(UINT16_MAX * volts / P.vbat_v))


@njit(cache=True, error_model="numpy")
def rotor_thrust_n(pwm, P):
    """Thrust [N] of a rotor driven at PWM ratio ``pwm`` [counts] from the battery."""
    if pwm <= 0.0:
        return 0.0
    v = P.vbat_v * pwm / UINT16_MAX
    return max(0.0, P.vm2t0 + v * (P.vm2t1 + v * (P.vm2t2 + v * P.vm2t3)))


@njit(cache=True, error_model="numpy")
def _commanded_thrust_n(cmd, P):
    """Rotor thrust [N] a motor command [counts] asks for; 0 below THRUST_MIN (motor off)."""
    thrust = cmd / UINT16_MAX * P.thrust_max_n
    return thrust if thrust >= P.thrust_min_n else 0.0


@njit(cache=True, error_model="numpy")
def motors_rpm(m1, m2, m3, m4, P):
    """Uncapped motor commands [counts] -> rotor speeds [rpm] (compensation, cap, thrust, kf)."""
    kf = P.kf
    t_bat = rotor_thrust_n(UINT16_MAX, P)  # a rotor's thrust at full battery voltage
    if P.vbat_v >= 2.0 and max(max(m1, m2), max(m3, m4)) / UINT16_MAX * P.thrust_max_n <= t_bat:
        # No PWM reaches 65535, so compensation and motor undo each other exactly (up to the
        # firmware's integer PWM, below 2e-5 of full scale): skip the cubic roots.
        return (
            math.sqrt(_commanded_thrust_n(m1, P) / kf), math.sqrt(_commanded_thrust_n(m2, P) / kf),
            math.sqrt(_commanded_thrust_n(m3, P) / kf), math.sqrt(_commanded_thrust_n(m4, P) / kf),
        )  # fmt: skip
    w1, w2, w3, w4 = motor_pwm(m1, P), motor_pwm(m2, P), motor_pwm(m3, P), motor_pwm(m4, P)
    red = max(0.0, max(max(w1, w2), max(w3, w4)) - UINT16_MAX)
    w1, w2 = max(w1 - red, P.idle_thrust), max(w2 - red, P.idle_thrust)
    w3, w4 = max(w3 - red, P.idle_thrust), max(w4 - red, P.idle_thrust)
    return (
        math.sqrt(rotor_thrust_n(w1, P) / kf), math.sqrt(rotor_thrust_n(w2, P) / kf),
        math.sqrt(rotor_thrust_n(w3, P) / kf), math.sqrt(rotor_thrust_n(w4, P) / kf),
    )  # fmt: skip


# --------------------------------------------------------------------------- the loops
@njit(cache=True, error_model="numpy")
def _reset_all(S, i, px, py, pz, roll, pitch, yaw):
    """``controllerResetAllPids``: position PIDs from the position, attitude from the attitude."""
    _pid_reset(S, i, PID_X, px)
    _pid_reset(S, i, PID_Y, py)
    _pid_reset(S, i, PID_Z, pz)
    _pid_reset(S, i, PID_VX, 0.0)
    _pid_reset(S, i, PID_VY, 0.0)
    _pid_reset(S, i, PID_VZ, 0.0)
    _pid_reset(S, i, PID_ROLL, roll)
    _pid_reset(S, i, PID_PITCH, pitch)
    _pid_reset(S, i, PID_YAW, yaw)
    _pid_reset(S, i, PID_ROLL_RATE, 0.0)
    _pid_reset(S, i, PID_PITCH_RATE, 0.0)
    _pid_reset(S, i, PID_YAW_RATE, 0.0)
    S[i, ATT_DES_ROLL] = roll
    S[i, ATT_DES_PITCH] = pitch


# The long PID calls below read better wrapped by hand.
# fmt: off
@njit(cache=True, error_model="numpy")
def _position_velocity(S, i, mode_xy, mode_z, sx, sy, sz, px, py, pz, vx, vy, vz, yaw_deg, P):
    """The 100 Hz position and velocity loops: set desired roll/pitch [deg] and thrust [counts]."""
    dt = 1.0 / P.position_hz
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    filt = P.posvel_filt_on
    fb0, fb1, fb2, fa1, fa2 = P.posvel_b0, P.posvel_b1, P.posvel_b2, P.posvel_a1, P.posvel_a2
    if mode_xy == MODE_ABS:
        lim = P.vel_max_xy_mps * P.vel_max_overhead
        vsx = pid_update(S, i, PID_X, sx * c + sy * s, px * c + py * s, P.pos_kp_xy, P.pos_ki_xy,
                         P.pos_kd_xy, P.pos_kff_xy, P.posvel_ilimit, lim, dt, False, filt, fb0, fb1, fb2, fa1, fa2)
        vsy = pid_update(S, i, PID_Y, -sx * s + sy * c, -px * s + py * c, P.pos_kp_xy, P.pos_ki_xy,
                         P.pos_kd_xy, P.pos_kff_xy, P.posvel_ilimit, lim, dt, False, filt, fb0, fb1, fb2, fa1, fa2)
    else:  # world-frame velocity setpoint, turned into the body-yaw frame
        vsx, vsy = sx * c + sy * s, sy * c - sx * s
    if mode_z == MODE_ABS:
        lim = max(P.vel_max_z_mps, P.vel_z_floor_mps) * P.vel_max_overhead
        vsz = pid_update(S, i, PID_Z, sz, pz, P.pos_kp_z, P.pos_ki_z, P.pos_kd_z, P.pos_kff_z,
                         P.posvel_ilimit, lim, dt, False, filt, fb0, fb1, fb2, fa1, fa2)
    else:
        vsz = sz
    # Velocity loop, body-yaw frame for x/y. A positive x-velocity error pitches the nose down,
    # which is a negative (legacy) pitch; a positive y error rolls left, a negative roll.
    bvx, bvy = vx * c + vy * s, -vx * s + vy * c
    lim = P.rp_limit_deg * P.rp_limit_overhead
    pitch = -pid_update(S, i, PID_VX, vsx, bvx, P.vel_kp_xy, P.vel_ki_xy, P.vel_kd_xy, P.vel_kff_xy,
                        P.posvel_ilimit, lim, dt, False, filt, fb0, fb1, fb2, fa1, fa2)
    roll = -pid_update(S, i, PID_VY, vsy, bvy, P.vel_kp_xy, P.vel_ki_xy, P.vel_kd_xy, P.vel_kff_xy,
                       P.posvel_ilimit, lim, dt, False, filt, fb0, fb1, fb2, fa1, fa2)
    S[i, ATT_DES_ROLL] = min(max(roll, -P.rp_limit_deg), P.rp_limit_deg)
    S[i, ATT_DES_PITCH] = min(max(pitch, -P.rp_limit_deg), P.rp_limit_deg)
    raw = pid_update(S, i, PID_VZ, vsz, vz, P.vel_kp_z, P.vel_ki_z, P.vel_kd_z, P.vel_kff_z, P.posvel_ilimit,
                     float(int(UINT16_MAX) // 2) / P.thrust_scale, dt, False, filt, fb0, fb1, fb2, fa1, fa2)
    thrust = raw * P.thrust_scale + P.thrust_base
    if thrust < P.thrust_min:
        thrust = P.thrust_min
    S[i, ACTUATOR_THRUST] = min(max(thrust, 0.0), UINT16_MAX)


@njit(cache=True, error_model="numpy")
def _attitude_rate(S, i, roll, pitch, yaw, gx, gy, gz, P):
    """The 500 Hz attitude [deg] and rate [deg/s] loops: set the int16 roll/pitch/yaw commands."""
    dt = 1.0 / P.attitude_hz
    fa, fr = P.att_filt_on, P.rate_filt_on
    rr = pid_update(S, i, PID_ROLL, S[i, ATT_DES_ROLL], roll, P.att_kp_rp, P.att_ki_rp, P.att_kd_rp, 0.0,
                    P.att_ilimit_rp, 0.0, dt, False, fa, P.att_b0, P.att_b1, P.att_b2, P.att_a1, P.att_a2)
    rp = pid_update(S, i, PID_PITCH, S[i, ATT_DES_PITCH], pitch, P.att_kp_rp, P.att_ki_rp, P.att_kd_rp, 0.0,
                    P.att_ilimit_rp, 0.0, dt, False, fa, P.att_b0, P.att_b1, P.att_b2, P.att_a1, P.att_a2)
    ry = pid_update(S, i, PID_YAW, S[i, ATT_DES_YAW], yaw, P.att_kp_yaw, P.att_ki_yaw, P.att_kd_yaw, 0.0,
                    P.att_ilimit_yaw, 0.0, dt, True, fa, P.att_b0, P.att_b1, P.att_b2, P.att_a1, P.att_a2)
    S[i, RATE_DES_ROLL], S[i, RATE_DES_PITCH], S[i, RATE_DES_YAW] = rr, rp, ry
    # The rate loop sees -gyro.y for pitch: the legacy pitch sign again.
    S[i, CMD_ROLL] = saturate_int16(pid_update(
        S, i, PID_ROLL_RATE, rr, gx, P.rate_kp_rp, P.rate_ki_rp, P.rate_kd_rp, 0.0, P.rate_ilimit_rp, 0.0, dt,
        False, fr, P.rate_b0, P.rate_b1, P.rate_b2, P.rate_a1, P.rate_a2))  # fmt: skip
    S[i, CMD_PITCH] = saturate_int16(pid_update(
        S, i, PID_PITCH_RATE, rp, -gy, P.rate_kp_rp, P.rate_ki_rp, P.rate_kd_rp, 0.0, P.rate_ilimit_rp, 0.0, dt,
        False, fr, P.rate_b0, P.rate_b1, P.rate_b2, P.rate_a1, P.rate_a2))  # fmt: skip
    S[i, CMD_YAW] = -saturate_int16(pid_update(
        S, i, PID_YAW_RATE, ry, gz, P.rate_kp_yaw, P.rate_ki_yaw, P.rate_kd_yaw, 0.0, P.rate_ilimit_yaw, 0.0, dt,
        False, fr, P.rate_b0, P.rate_b1, P.rate_b2, P.rate_a1, P.rate_a2))  # fmt: skip


# fmt: on


@njit(cache=True, error_model="numpy")
def _yaw_setpoint(S, i, mode_yaw, syaw, yaw_deg, P):
    """The 500 Hz yaw setpoint [deg]: absolute, or integrated from a yaw rate."""
    if mode_yaw == MODE_VELOCITY:
        des = cap_angle_deg(S[i, ATT_DES_YAW] + math.degrees(syaw) / P.attitude_hz)
        lim = P.yaw_max_delta_deg
        if lim != 0.0:
            delta = cap_angle_deg(des - yaw_deg)
            if delta > lim:
                des = yaw_deg + lim
            elif delta < -lim:
                des = yaw_deg - lim
    else:
        des = math.degrees(syaw)
    S[i, ATT_DES_YAW] = cap_angle_deg(des)


@njit(cache=True, error_model="numpy")
def crazyflie_pid_tick_mode(
    i, tick, S, mode_xy, mode_z, mode_yaw, sx, sy, sz, syaw, px, py, pz, vx, vy, vz, qx, qy, qz, qw, wx, wy, wz, P
):  # fmt: skip
    """One 1 kHz stabilizer tick of drone ``i`` for any setpoint mode; returns 4 rotor rpm.

    ``mode_xy``/``mode_z`` are :data:`MODE_ABS` (``sx, sy, sz`` positions [m, world]) or
    :data:`MODE_VELOCITY` (velocities [m/s, world]); with ``mode_yaw`` :data:`MODE_ABS`
    ``syaw`` is the yaw [rad], with :data:`MODE_VELOCITY` a yaw rate [rad/s] that moves the yaw
    setpoint (kept within ``yaw_max_delta_deg`` of the yaw when that is not 0).
    """
    gx = lpf2p_apply(S, i, GYRO_LPF, math.degrees(wx), P.gyro_b0, P.gyro_b1, P.gyro_b2, P.gyro_a1, P.gyro_a2)
    gy = lpf2p_apply(S, i, GYRO_LPF + 2, math.degrees(wy), P.gyro_b0, P.gyro_b1, P.gyro_b2, P.gyro_a1, P.gyro_a2)
    gz = lpf2p_apply(S, i, GYRO_LPF + 4, math.degrees(wz), P.gyro_b0, P.gyro_b1, P.gyro_b2, P.gyro_a1, P.gyro_a2)
    att_tick = tick % int(P.main_hz / P.attitude_hz) == 0
    pos_tick = tick % int(P.main_hz / P.position_hz) == 0
    first = S[i, INITIALISED] == 0.0
    if att_tick or pos_tick or first:  # the attitude is only read on these ticks
        roll, pitch, yaw = firmware_euler_deg(qx, qy, qz, qw)
        if first:  # the setpoint mode changed (first tick): reset every PID
            _reset_all(S, i, px, py, pz, roll, pitch, yaw)
            S[i, INITIALISED] = 1.0
        if att_tick:
            _yaw_setpoint(S, i, mode_yaw, syaw, yaw, P)
        if pos_tick:
            _position_velocity(S, i, mode_xy, mode_z, sx, sy, sz, px, py, pz, vx, vy, vz, yaw, P)
        if att_tick:
            _attitude_rate(S, i, roll, pitch, yaw, gx, gy, gz, P)
    thrust = S[i, ACTUATOR_THRUST]
    if thrust == 0.0:  # no thrust: motors off and every PID reset, as the firmware does
        roll, pitch, yaw = firmware_euler_deg(qx, qy, qz, qw)
        S[i, CMD_ROLL], S[i, CMD_PITCH], S[i, CMD_YAW] = 0.0, 0.0, 0.0
        _reset_all(S, i, px, py, pz, roll, pitch, yaw)
        S[i, ATT_DES_YAW] = yaw
    m1, m2, m3, m4 = power_distribution(thrust, S[i, CMD_ROLL], S[i, CMD_PITCH], S[i, CMD_YAW])
    return motors_rpm(m1, m2, m3, m4, P)


@njit(cache=True, error_model="numpy")
def crazyflie_pid_tick(i, tick, S, tx, ty, tz, tyaw, px, py, pz, vx, vy, vz, qx, qy, qz, qw, wx, wy, wz, P):
    """One 1 kHz tick with a position setpoint ``(tx, ty, tz)`` [m, world] and yaw ``tyaw`` [rad].

    Args:
        i: drone row in ``S``.
        tick: stabilizer tick counter; start at 0 (every loop runs) and add 1 per call.
        S: controller state (n, N_STATE), updated in place; zeros = not started.
        px, py, pz: measured position [m, world]; vx, vy, vz: velocity [m/s, world];
            qx, qy, qz, qw: attitude, body -> world; wx, wy, wz: body rates [rad/s, body].
        P: :class:`CrazyfliePidParams`.

    Returns:
        (rpm0, rpm1, rpm2, rpm3): rotor speeds [rpm] in the order of ``env/physics.py``.
    """
    return crazyflie_pid_tick_mode(
        i, tick, S, MODE_ABS, MODE_ABS, MODE_ABS, tx, ty, tz, tyaw,
        px, py, pz, vx, vy, vz, qx, qy, qz, qw, wx, wy, wz, P,
    )  # fmt: skip


@njit(cache=True, error_model="numpy")
def crazyflie_pid_tick_velocity(i, tick, S, svx, svy, tz, tyaw, px, py, pz, vx, vy, vz, qx, qy, qz, qw, wx, wy, wz, P):
    """One tick with a horizontal velocity setpoint ``(svx, svy)`` [m/s, world] at height ``tz`` [m].

    Same arguments and return as :func:`crazyflie_pid_tick`; world-frame xy velocity, absolute
    height and yaw (the firmware turns the velocity into its body-yaw frame).
    """
    return crazyflie_pid_tick_mode(
        i, tick, S, MODE_VELOCITY, MODE_ABS, MODE_ABS, svx, svy, tz, tyaw,
        px, py, pz, vx, vy, vz, qx, qy, qz, qw, wx, wy, wz, P,
    )  # fmt: skip


@njit(cache=True, error_model="numpy")
def crazyflie_pid_step(tick, S, target, target_yaw, pos, vel, quat, omega, P, rpm_out):
    """One tick for every drone: position setpoints ``target`` (n, 3) [m], ``target_yaw`` (n,) [rad].

    ``pos``, ``vel`` (n, 3), ``quat`` (n, 4) scalar-last, ``omega`` (n, 3) [rad/s, body];
    writes rotor speeds [rpm] into ``rpm_out`` (n, 4).
    """
    for i in range(pos.shape[0]):
        r = crazyflie_pid_tick(
            i, tick, S, target[i, 0], target[i, 1], target[i, 2], target_yaw[i],
            pos[i, 0], pos[i, 1], pos[i, 2], vel[i, 0], vel[i, 1], vel[i, 2],
            quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3], omega[i, 0], omega[i, 1], omega[i, 2], P,
        )  # fmt: skip
        rpm_out[i, 0], rpm_out[i, 1], rpm_out[i, 2], rpm_out[i, 3] = r[0], r[1], r[2], r[3]


# --------------------------------------------------------------------------- the seam
class CrazyfliePidState(NamedTuple):
    """Per-drone state behind the controller seam (:mod:`tornadodrone.env.controllers`)."""

    s: np.ndarray  # (n, N_STATE) float64: the layout above (integrals, filters, held commands)


def params(physics_dt_s: float, kf: float = cf.KF_N_PER_RPM2) -> CrazyfliePidParams:
    """The cascade at one tick per physics step ``physics_dt_s`` [s].

    The World builds every controller's params; below 1 kHz (the DSL rates) this one is built
    at the firmware's 1 kHz so that it exists, and the profile refuses to fly it there.
    """
    hz = round(1.0 / physics_dt_s)
    return default_params(kf=kf, main_hz=float(hz) if hz >= 1000 and hz % 500 == 0 else 1000.0)


def make_state(n: int) -> CrazyfliePidState:
    """Not-started state for ``n`` drones (the first tick resets every PID from the measured state)."""
    return CrazyfliePidState(new_state(n))


def reset_state(state: CrazyfliePidState, idx: np.ndarray) -> None:
    """Start drones ``idx`` afresh."""
    state.s[idx] = 0.0


@njit(cache=True, error_model="numpy")
def gyro_tick(S, i, wx, wy, wz, P):
    """The gyro low-pass alone, for a tick on which no loop runs (its output is read on loop ticks)."""
    k = GYRO_LPF
    lpf2p_apply(S, i, k, math.degrees(wx), P.gyro_b0, P.gyro_b1, P.gyro_b2, P.gyro_a1, P.gyro_a2)
    lpf2p_apply(S, i, k + 2, math.degrees(wy), P.gyro_b0, P.gyro_b1, P.gyro_b2, P.gyro_a1, P.gyro_a2)
    lpf2p_apply(S, i, k + 4, math.degrees(wz), P.gyro_b0, P.gyro_b1, P.gyro_b2, P.gyro_a1, P.gyro_a2)


@njit(cache=True, inline="always", error_model="numpy")
def update(tick, G, S, i, tx, ty, tz, tyaw, px, py, pz, vx, vy, vz, q, R, wx, wy, wz, c0, c1, c2, c3):
    """The seam's call: one stabilizer tick of drone ``i`` (every tick; the loops pick their ticks).

    On a tick where no loop runs the firmware still filters the gyro and redoes the power
    distribution and motor mapping, but from the same thrust and int16 commands, so the rotor
    command is the last one, ``c0..c3``: we filter the gyro and return it (half the work at 1 kHz).
    """
    if tick % int(G.main_hz / G.attitude_hz) != 0 and S.s[i, INITIALISED] != 0.0:
        gyro_tick(S.s, i, wx, wy, wz, G)
        return c0, c1, c2, c3
    return crazyflie_pid_tick(
        i, tick, S.s, tx, ty, tz, tyaw, px, py, pz, vx, vy, vz, q[0], q[1], q[2], q[3], wx, wy, wz, G
    )
