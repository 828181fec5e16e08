"""The Crazyflie firmware PID (env/controllers/crazyflie_pid.py): rates, gains, limits, closed loop.

Constants are checked against the values cited from bitcraze/crazyflie-firmware (module
docstring); the closed loops run in the existing World at 1 kHz, open loop (``step_rpm``), with
the controller called once per physics step as the stabilizer's tick.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tornadodrone.env import crazyflie as cf
from tornadodrone.env.controllers import crazyflie_pid as cp
from tornadodrone.env.world import World
from tornadodrone.profiles import EnvConfig

P = cp.default_params()
LEVEL = (0.0, 0.0, 0.0, 1.0)


def tick(S, k, target=(0.0, 0.0, 1.0), yaw=0.0, pos=(0.0, 0.0, 1.0), vel=(0.0, 0.0, 0.0), quat=LEVEL, omega=(0, 0, 0)):
    return cp.crazyflie_pid_tick(0, k, S, *target, yaw, *pos, *vel, *quat, *omega, P)


def started() -> np.ndarray:
    """A state after its first tick (tick 0: reset, every loop once) at hover on the target."""
    S = cp.new_state(1)
    tick(S, 0)
    return S


# ----------------------------------------------------------------------------- constants
def test_default_constants_are_the_cited_firmware_values():
    expected = {
        "main_hz": 1000, "attitude_hz": 500, "position_hz": 100,
        "pos_kp_xy": 2, "pos_ki_xy": 0, "pos_kd_xy": 0, "pos_kp_z": 2, "pos_ki_z": 0.5, "pos_kd_z": 0,
        "vel_kp_xy": 25, "vel_ki_xy": 1, "vel_kd_xy": 0, "vel_kp_z": 25, "vel_ki_z": 15, "vel_kd_z": 0,
        "posvel_ilimit": 5000, "vel_max_xy_mps": 1.0, "vel_max_z_mps": 1.0, "vel_max_overhead": 1.1,
        "rp_limit_deg": 20, "rp_limit_overhead": 1.1, "thrust_base": 36000, "thrust_min": 20000,
        "thrust_scale": 1000, "att_kp_rp": 6, "att_ki_rp": 3, "att_kd_rp": 0, "att_ilimit_rp": 20,
        "att_kp_yaw": 6, "att_ki_yaw": 1, "att_kd_yaw": 0.35, "att_ilimit_yaw": 360,
        "rate_kp_rp": 250, "rate_ki_rp": 500, "rate_kd_rp": 2.5, "rate_ilimit_rp": 33.3,
        "rate_kp_yaw": 120, "rate_ki_yaw": 16.7, "rate_kd_yaw": 0, "rate_ilimit_yaw": 166.7,
        "att_filt_on": 0, "rate_filt_on": 0, "posvel_filt_on": 1, "yaw_max_delta_deg": 0,
        "thrust_max_n": 0.12, "thrust_min_n": 0.0128, "idle_thrust": 0, "kf": cf.KF_N_PER_RPM2,
    }  # fmt: skip
    for name, value in expected.items():
        assert getattr(P, name) == pytest.approx(value), name


def test_lpf2p_is_the_firmware_butterworth():
    b0, b1, b2, a1, a2 = cp.lpf2p_coeffs(1000.0, 80.0)
    assert (b0 + b1 + b2) / (1 + a1 + a2) == pytest.approx(1.0)  # unit DC gain
    z = np.exp(-2j * np.pi * 80.0 / 1000.0)
    gain = abs((b0 + b1 * z + b2 * z * z) / (1 + a1 * z + a2 * z * z))
    assert gain == pytest.approx(1 / math.sqrt(2), rel=1e-6)  # -3 dB at the cutoff
    assert (P.gyro_b0, P.gyro_a1) == pytest.approx((b0, a1))


# ----------------------------------------------------------------------------- loop rates
def test_each_loop_runs_at_its_rate_inside_the_1khz_tick():
    S = cp.new_state(1)
    ran_pos, ran_rate = [], []
    for k in range(1000):
        before_vx, before_rate = S[0, 4 * cp.PID_VX + cp.PREV], S[0, 4 * cp.PID_ROLL_RATE + cp.PREV]
        # Measurements change every tick, so a loop that runs moves its stored measurement.
        tick(S, k, vel=(0.01 * (k + 1), 0.0, 0.0), omega=(0.001 * (k + 1), 0.0, 0.0))
        ran_pos.append(S[0, 4 * cp.PID_VX + cp.PREV] != before_vx)
        ran_rate.append(S[0, 4 * cp.PID_ROLL_RATE + cp.PREV] != before_rate)
    ticks = np.arange(1000)
    assert np.array_equal(np.flatnonzero(ran_pos), ticks[ticks % 10 == 0])  # 100 Hz
    assert np.array_equal(np.flatnonzero(ran_rate), ticks[ticks % 2 == 0])  # 500 Hz


def test_gyro_filter_runs_every_tick_in_front_of_the_rate_loop():
    S = started()
    for k in range(1, 4):
        tick(S, k, omega=(1.0, 0.0, 0.0))
    # Tick 2 fed the rate loop the filtered gyro after two samples of a 1 rad/s step.
    S2 = cp.new_state(1)
    y = [cp.lpf2p_apply(S2, 0, cp.GYRO_LPF, math.degrees(1.0), *cp.lpf2p_coeffs(1000, 80)) for _ in range(2)]
    assert S[0, 4 * cp.PID_ROLL_RATE + cp.PREV] == pytest.approx(y[1])
    assert 0 < y[1] < math.degrees(1.0)


# ----------------------------------------------------------------------------- gains and limits
def test_position_and_velocity_loops_gains():
    S = started()
    tick(S, 10, target=(0.3, 0.0, 1.1))  # 0.3 m ahead, 0.1 m below the target, at rest
    vx_sp = 2.0 * 0.3  # position P only (ki = 0)
    assert S[0, cp.ATT_DES_PITCH] == pytest.approx(-(25.0 * vx_sp + 1.0 * vx_sp * 0.01))
    vz_sp = 2.0 * 0.1 + 0.5 * 0.1 * 0.01
    assert S[0, cp.ACTUATOR_THRUST] == pytest.approx(36000 + 1000 * (25.0 * vz_sp + 15.0 * vz_sp * 0.01))


def test_velocity_and_tilt_limits():
    S = started()
    tick(S, 10, target=(5.0, -5.0, 1.0))
    # 5 m away: velocity setpoint 1.1 m/s, velocity PID clipped at 22 deg, attitude at 20 deg.
    assert S[0, cp.ATT_DES_PITCH] == pytest.approx(-20.0)
    assert S[0, cp.ATT_DES_ROLL] == pytest.approx(20.0)  # target towards -y: roll right (+)
    S = started()
    tick(S, 10, target=(0.0, 0.0, 0.0), vel=(0.0, 0.0, -1.0))  # 1 m too high, sinking at 1 m/s
    vz_err = -1.1 - -1.0  # the z velocity setpoint is clipped at 1.1 m/s
    assert S[0, cp.ACTUATOR_THRUST] == pytest.approx(36000 + 1000 * (25 * vz_err + 15 * vz_err * 0.01))
    tick(S, 20, target=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 2.0))  # far too fast upwards: thrust floor
    assert S[0, cp.ACTUATOR_THRUST] == 20000.0


def test_attitude_and_rate_loop_gains_and_int16_saturation():
    S = started()
    S[0, cp.ATT_DES_ROLL] = 10.0
    tick(S, 2)  # attitude tick only (no position loop on tick 2)
    rate_sp = 6.0 * 10.0 + 3.0 * 10.0 * 0.002
    assert S[0, cp.RATE_DES_ROLL] == pytest.approx(rate_sp)
    integ = (rate_sp + 0.0) * 0.002  # the rate integral after this tick; tick 0 added 0
    assert S[0, cp.CMD_ROLL] == float(int(250.0 * rate_sp + 500.0 * integ))
    S = started()
    S[0, cp.ATT_DES_PITCH] = 200.0
    tick(S, 2)
    assert S[0, cp.CMD_PITCH] == 32767.0


def test_yaw_error_wraps_and_yaw_command_is_negated():
    S = cp.new_state(1)
    yaw_q = (0.0, 0.0, math.sin(math.radians(-179) / 2), math.cos(math.radians(-179) / 2))
    tick(S, 0, yaw=math.radians(179.0), quat=yaw_q)
    # 179 deg wanted at -179 deg: the short way is -2 deg, not +358.
    assert S[0, cp.RATE_DES_YAW] == pytest.approx(6.0 * -2.0 + 1.0 * -2.0 * 0.002, abs=1e-6)
    assert S[0, cp.CMD_YAW] > 0  # negative yaw-rate output, negated for the mixer


def test_integral_limits():
    S = started()
    S[0, cp.ATT_DES_ROLL] = 20.0
    for k in range(2, 40000, 2):
        tick(S, k, target=(0.0, 0.0, 1.0))
        S[0, cp.ATT_DES_ROLL] = 20.0
    assert S[0, 4 * cp.PID_ROLL + cp.INTEG] == pytest.approx(20.0)
    assert S[0, 4 * cp.PID_ROLL_RATE + cp.INTEG] == pytest.approx(33.3)


def test_power_distribution_and_motor_mapping():
    assert cp.power_distribution(36000.0, 1000.0, 0.0, 0.0) == (35500.0, 35500.0, 36500.0, 36500.0)
    assert cp.power_distribution(36000.0, 0.0, 1000.0, 0.0) == (36500.0, 35500.0, 35500.0, 36500.0)
    assert cp.power_distribution(36000.0, 0.0, 0.0, 100.0) == (36100.0, 35900.0, 36100.0, 35900.0)
    for cmd in (12000.0, 36000.0, 65535.0):
        thrust = cp.rotor_thrust_n(cp.motor_pwm(cmd, P), P)
        assert thrust == pytest.approx(cmd / 65535 * 0.12, abs=2e-5)  # battery-compensated: linear
    assert cp.motor_pwm(6000.0, P) == 0.0  # below THRUST_MIN (0.0128 N): motor off
    rpm = cp.motors_rpm(36000.0, 30000.0, 11000.0, 65535.0, P)
    assert rpm[0] == pytest.approx(math.sqrt(36000 / 65535 * 0.12 / cf.KF_N_PER_RPM2), rel=1e-3)
    for k, cmd in enumerate((36000.0, 30000.0, 11000.0, 65535.0)):  # the uncapped shortcut = the full chain
        full = math.sqrt(cp.rotor_thrust_n(cp.motor_pwm(cmd, P), P) / cf.KF_N_PER_RPM2)
        assert rpm[k] == pytest.approx(full, rel=1e-4, abs=1e-9)
    # A command beyond the battery: every PWM drops by the same excess over 65535.
    low = cp.default_params(vbat_v=2.5)
    w = [cp.motor_pwm(c, low) for c in (65535.0, 40000.0)]
    assert w[0] > 65535
    r = cp.motors_rpm(65535.0, 40000.0, 40000.0, 40000.0, low)
    assert cp.rotor_thrust_n(w[1] - (w[0] - 65535), low) == pytest.approx(r[1] ** 2 * cf.KF_N_PER_RPM2)


def test_signs_at_the_edge():
    """A target ahead pitches the nose down (front rotors 0 and 3 slow); left rolls left; yaw +."""
    for target, yaw, slower in [((0.5, 0, 1), 0.0, (0, 3)), ((0, 0.5, 1), 0.0, (2, 3)), ((0, 0, 1), 0.3, (0, 2))]:
        S = cp.new_state(1)
        rpm = tick(S, 0, target=target, yaw=yaw)
        faster = [k for k in range(4) if k not in slower]
        assert max(rpm[k] for k in slower) < min(rpm[k] for k in faster), (target, yaw, rpm)


def test_euler_in_firmware_convention():
    pitch_rad = math.radians(10)  # ZYX pitch +10 deg: nose down
    q = (0.0, math.sin(pitch_rad / 2), 0.0, math.cos(pitch_rad / 2))
    roll, pitch, yaw = cp.firmware_euler_deg(*q)
    assert (roll, pitch, yaw) == pytest.approx((0.0, -10.0, 0.0))


# ----------------------------------------------------------------------------- closed loop
def fly(target_fn, seconds, start=(0.0, 0.0, 1.5), mass_scale=1.0, pre_s=3.0):
    """Hover ``pre_s`` at ``start``, then follow ``target_fn(t)``; log (t, pos, target) per tick."""
    w = World(EnvConfig(physics_hz=1000, policy_hz=50), 1)
    w.reset(seeds=np.array([1], dtype=np.uint64))
    w.pos[:], w.vel[:], w.omega[:], w.quat[:] = start, 0.0, 0.0, LEVEL
    w.pad.pos[:], w.pad.vel[:], w.pad.motion[:] = (2.5, 2.5, 0.5), 0.0, 0  # out of the way
    w.mass[:] = cf.MASS_KG * mass_scale
    S, rpm, yaw = cp.new_state(1), np.zeros((1, 4)), np.zeros(1)
    n_pre, n = int(pre_s * 1000), int(seconds * 1000)
    target = np.array([start], dtype=float)
    log = np.zeros((n, 8))
    for k in range(n_pre + n):
        t = (k - n_pre) / 1000.0
        target[0] = start if k < n_pre else target_fn(t)
        cp.crazyflie_pid_step(k, S, target, yaw, w.pos, w.vel, w.quat, w.omega, P, rpm)
        w.step_rpm(rpm, 1)
        if k >= n_pre:
            log[k - n_pre] = [t + 0.001, *w.pos[0], *target[0], math.degrees(w.tilt_rad[0])]
    assert w.status[0] == 0  # still flying: no crash, never left the arena
    return log


def step_response(t, y, y0, y1):
    """Rise time 10-90 % [s], overshoot [% of the step], settling time into +-5 % [s]."""
    s = (y - y0) / (y1 - y0)
    rise = t[np.argmax(s >= 0.9)] - t[np.argmax(s >= 0.1)]
    outside = np.flatnonzero(np.abs(s - 1) > 0.05)
    return rise, 100 * (s.max() - 1), t[outside[-1] + 1]


def test_x_step_of_half_a_metre():
    log = fly(lambda t: (0.5, 0.0, 1.5), 5.0)
    rise, overshoot, settle = step_response(log[:, 0], log[:, 1], 0.0, 0.5)
    assert 0.4 < rise < 0.65  # measured 0.52 s
    assert 5.0 < overshoot < 10.0  # measured 7.6 %
    assert settle < 1.6  # measured 1.29 s
    speed = np.abs(np.diff(log[:, 1])) * 1000
    assert speed.max() < 1.1  # the position loop's velocity limit
    assert log[:, 7].max() < 20.5  # the attitude limit (measured 15.8 deg)


def test_descent_of_half_a_metre_overshoots():
    log = fly(lambda t: (0.0, 0.0, 1.0), 6.0)
    rise, overshoot, settle = step_response(log[:, 0], log[:, 3], 1.5, 1.0)
    assert 0.5 < rise < 0.8  # measured 0.63 s
    assert 6.0 < overshoot < 12.0  # measured 10.3 %: 5.1 cm below the target (THRUST_MAX 0.12 N)
    assert settle < 5.0  # measured 4.5 s: the z integral (ki 0.5) undoes the overshoot slowly
    assert np.abs(np.diff(log[:, 3])).max() * 1000 < 1.1  # z velocity limit


def test_moving_target_is_trailed_by_a_constant_lag():
    log = fly(lambda t: (-1.5 + 0.46 * t, 0.0, 1.5), 5.0, start=(-1.5, 0.0, 1.5))
    lag = log[:, 4] - log[:, 1]
    early, late = lag[2000:3000].mean(), lag[4000:5000].mean()
    assert 0.22 < late < 0.26  # measured 0.237 m = 0.46 / 2 (position kp) + a little
    assert abs(late - early) < 0.005  # no xy position integral: it never catches up


@pytest.mark.parametrize("mass_scale", [0.9, 1.1])
def test_hover_with_ten_percent_mass_error(mass_scale):
    log = fly(lambda t: (0.0, 0.0, 1.5), 6.0, mass_scale=mass_scale, pre_s=0.0)
    z = log[:, 3]
    assert np.abs(z - 1.5).max() < 0.1  # measured dip 8.4 cm at +10 %, 0.4 cm at -10 %
    assert np.abs(z[-1000:] - 1.5).max() < 0.02  # the z integrals take up the mass error
    assert np.abs(log[:, 1:3]).max() < 0.01  # and xy holds


def test_velocity_setpoint_version_holds_the_commanded_velocity():
    w = World(EnvConfig(physics_hz=1000, policy_hz=50), 1)
    w.reset(seeds=np.array([1], dtype=np.uint64))
    w.pos[:], w.vel[:], w.omega[:], w.quat[:] = (-1.0, 0.0, 1.5), 0.0, 0.0, LEVEL
    w.pad.pos[:], w.pad.vel[:], w.pad.motion[:] = (2.5, 2.5, 0.5), 0.0, 0
    S = cp.new_state(1)
    for k in range(4000):
        p, v, q, o = w.pos[0], w.vel[0], w.quat[0], w.omega[0]
        rpm = cp.crazyflie_pid_tick_velocity(0, k, S, 0.3, -0.2, 1.5, 0.0, *p, *v, *q, *o, P)
        w.step_rpm(np.array([rpm]), 1)
    assert w.vel[0, :2] == pytest.approx((0.3, -0.2), abs=0.02)
    assert w.pos[0, 2] == pytest.approx(1.5, abs=0.03)


def test_quarter_metre_target_steps_top_out_near_half_a_metre_per_second():
    """The agent's 0.25 m steps at 30 Hz: position kp 2 turns them into about 0.5 m/s."""
    w = World(EnvConfig(physics_hz=1000, policy_hz=50), 1)
    w.reset(seeds=np.array([1], dtype=np.uint64))
    w.pos[:], w.vel[:], w.omega[:], w.quat[:] = (-2.0, 0.0, 1.5), 0.0, 0.0, LEVEL
    w.pad.pos[:], w.pad.vel[:], w.pad.motion[:] = (2.5, 2.5, 0.5), 0.0, 0
    S, rpm, yaw, target = cp.new_state(1), np.zeros((1, 4)), np.zeros(1), w.pos.copy()
    speed = []
    for k in range(4000):
        if k % 33 == 0:  # a new target every policy step (30 Hz), 0.25 m ahead of the drone
            target[0] = (w.pos[0, 0] + 0.25, 0.0, 1.5)
        cp.crazyflie_pid_step(k, S, target, yaw, w.pos, w.vel, w.quat, w.omega, P, rpm)
        w.step_rpm(rpm, 1)
        speed.append(w.vel[0, 0])
    assert 0.44 < np.mean(speed[2000:]) < 0.52  # measured 0.47 m/s
    assert max(speed) < 0.6


def test_yaw_step_and_position_hold_in_the_yawed_frame():
    w = World(EnvConfig(physics_hz=1000, policy_hz=50), 1)
    w.reset(seeds=np.array([1], dtype=np.uint64))
    w.pos[:], w.vel[:], w.omega[:], w.quat[:] = (0.0, 0.0, 1.5), 0.0, 0.0, LEVEL
    w.pad.pos[:], w.pad.vel[:], w.pad.motion[:] = (2.5, 2.5, 0.5), 0.0, 0
    S, rpm, yaw, target = cp.new_state(1), np.zeros((1, 4)), np.array([3.0]), np.array([[0.0, 0.3, 1.5]])
    for k in range(3000):  # turn most of a half turn while moving 0.3 m sideways
        cp.crazyflie_pid_step(k, S, target, yaw, w.pos, w.vel, w.quat, w.omega, P, rpm)
        w.step_rpm(rpm, 1)
    assert w.rpy[0, 2] == pytest.approx(3.0, abs=0.15)  # measured 3.08 rad: the yaw integral overshoots a little
    assert w.pos[0] == pytest.approx((0.0, 0.3, 1.5), abs=0.04)


def test_yaw_rate_mode_moves_the_yaw_setpoint_at_500_hz():
    S = cp.new_state(1)
    for k in range(1000):  # 1 s at 0.5 rad/s
        cp.crazyflie_pid_tick_mode(
            0, k, S, cp.MODE_ABS, cp.MODE_ABS, cp.MODE_VELOCITY, 0.0, 0.0, 1.0, 0.5,
            0.0, 0.0, 1.0, 0.0, 0.0, 0.0, *LEVEL, 0.0, 0.0, 0.0, P,
        )  # fmt: skip
    assert S[0, cp.ATT_DES_YAW] == pytest.approx(math.degrees(0.5))  # 500 steps of 0.5 rad/s * 2 ms
