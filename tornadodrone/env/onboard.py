"""The drone's own imperfections: onboard estimate, airframe errors and disturbances.

A real Crazyflie does not fly on the truth. Its controller reads the onboard Kalman estimate,
which fuses motion-capture frames that arrive late and noisy with an accelerometer that carries a
bias; its thrust axis is never quite the body axis; its rotors differ; the air is turbulent. Each
of these is a stage here, switched on by the realism profile (:class:`~tornadodrone.profiles.RealismConfig`);
with the stage off the kernel skips it and the world is exactly the ideal one.

Onboard estimate
    The firmware's error-state Kalman filter (Mueller, Hamer and D'Andrea, ICRA 2015, as in
    ``estimator_kalman.c``) predicts at 100 Hz from the IMU and fuses each external pose. Near
    hover its position and velocity dynamics decouple into one ``[p, v]`` filter per world axis:
    prediction with the measured acceleration, correction with the measured position. We run
    that filter with its steady-state gain, computed once (:func:`steady_state_gains`) from the
    firmware's own noise constants: process noise ``procNoiseAcc_xy = 0.5``, ``procNoiseAcc_z =
    1.0`` (added as ``(a dt^2)^2`` to position and ``(a dt)^2`` to velocity variance each
    predict, ``kalman_core.c``), external-position std 0.01 m (``crtp_localization_service.c``).
    The filter's gains settle within a second of start, so the steady-state gain is the one
    a flight flies on. The accelerometer is synthesised from the true motion: the mean
    acceleration over the predict period plus a per-episode bias and white noise. Each mocap
    frame is the true position ``mocap_latency_s`` ago plus a per-episode origin bias and the
    white noise ``mocap_noise_m`` of the agent's own mocap view, and is lost with probability
    ``mocap_dropout``.

Airframe errors (drawn per episode from the episode seed)
    A thrust axis tilted from the body z axis (standing in for every tilt-equivalent error:
    thrust-axis and attitude-estimate misalignment, a mocap body defined off level; the
    firmware's x/y velocity integrator is all that removes them), a per-rotor thrust spread
    (which, with a centre-of-mass offset, shows as a roll/pitch torque the attitude loop holds
    against), and a coloured (Ornstein-Uhlenbeck) force and torque disturbance held over each
    policy step.

Noise inside the compiled kernel is counter based (:func:`normal` is :func:`tornadodrone.env.rng.normal`
in numba), so an episode stays a pure function of its seed whatever batch it runs in.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from tornadodrone.env import rng

# Firmware constants (bitcraze/crazyflie-firmware): Kalman process noise and the external-position std.
PROC_NOISE_ACC_XY = 0.5  # [m/s^2] kalman_core defaults
PROC_NOISE_ACC_Z = 1.0  # [m/s^2]
EXT_POS_STD_M = 0.01  # [m] crtp_localization_service.c extPosStdDev
ESTIMATOR_HZ = 100.0  # the firmware's Kalman predict rate and NanoBench's Vicon rate

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_C1 = np.uint64(0xBF58476D1CE4E5B9)
_C2 = np.uint64(0x94D049BB133111EB)
_STREAM = np.uint64(0xD1B54A32D192ED03)
_TWO_PI = 2.0 * math.pi

# Noise streams of the kernel (the per-episode draws of :func:`draw_episode` use 110-129).
STREAM_SENSORS = 200  # 200, 201, 202: three normal pairs per predict: (acc x, y), (acc z, mocap x), (mocap y, z)
STREAM_DROPOUT = 220
STREAM_DISTURBANCE = 230  # 230, 231, 232: three normal pairs per policy step: force x, y, z, torque x, y, z


class OnboardParams(NamedTuple):
    """Constants of the onboard stages (floats only: numba passes them by value)."""

    estimator_on: float  # 1: the controller flies on the estimate; 0: on the true state
    period_ticks: float  # physics ticks per estimator predict (and mocap frame)
    period_s: float  # [s]
    gain_p_xy: float  # steady-state Kalman gain of a position innovation on position
    gain_v_xy: float  # ... on velocity [1/s]
    gain_p_z: float
    gain_v_z: float
    lag_ticks: float  # physics ticks from a mocap frame's pose to the predict that fuses it
    acc_noise_mps2: float  # [m/s^2] white accelerometer noise per predict
    mocap_jitter_m: float  # [m] white noise on each mocap frame
    mocap_dropout: float  # probability a frame is lost
    tilt_on: float  # 1: thrust tilt and rotor spread are applied
    dist_on: float  # 1: the coloured disturbance acts
    dist_tau_s: float  # [s] its correlation time
    force_sigma_n: float  # [N] its stationary std per force axis (world)
    torque_sigma_nm: float  # [N m] per torque axis (body)


def steady_state_gains(period_s: float, proc_noise_acc: float, meas_std_m: float) -> tuple[float, float]:
    """Steady-state Kalman gain ``(k_p, k_v)`` of a ``[p, v]`` filter driven by acceleration.

    Predict ``p += v dt + a dt^2 / 2``, ``v += a dt`` with process noise ``(a_n dt^2)^2`` on ``p``
    and ``(a_n dt)^2`` on ``v`` (the firmware's form), then update with a position of std
    ``meas_std_m``. Returns the gains of the update that follows a predict.
    """
    from scipy.linalg import solve_discrete_are  # scipy comes with filterpy

    F = np.array([[1.0, period_s], [0.0, 1.0]])
    H = np.array([[1.0, 0.0]])
    Q = np.diag([(proc_noise_acc * period_s**2) ** 2, (proc_noise_acc * period_s) ** 2])
    R = np.array([[meas_std_m**2]])
    P = solve_discrete_are(F.T, H.T, Q, R)  # a-priori covariance
    K = P @ H.T / (H @ P @ H.T + R)
    return float(K[0, 0]), float(K[1, 0])


def period_ticks(physics_hz: int) -> int:
    """Physics ticks per estimator predict (and mocap frame)."""
    return max(1, round(physics_hz / ESTIMATOR_HZ))


def make_params(physics_hz: int, real) -> OnboardParams:
    """The onboard stages of realism ``real`` (:class:`~tornadodrone.profiles.RealismConfig`) at ``physics_hz``.

    Without the onboard estimator its gains are left 0: the kernel never reads them.
    """
    ticks = period_ticks(physics_hz)
    period = ticks / physics_hz
    kp_xy = kv_xy = kp_z = kv_z = 0.0
    if real.onboard_estimator:
        kp_xy, kv_xy = steady_state_gains(period, PROC_NOISE_ACC_XY, EXT_POS_STD_M)
        kp_z, kv_z = steady_state_gains(period, PROC_NOISE_ACC_Z, EXT_POS_STD_M)
    tilt_on = real.thrust_tilt_deg > 0.0 or real.rotor_spread > 0.0
    dist_on = real.force_noise_n > 0.0 or real.torque_noise_nm > 0.0
    return OnboardParams(
        float(real.onboard_estimator), float(ticks), period, kp_xy, kv_xy, kp_z, kv_z,
        float(mocap_lag_ticks(physics_hz, real)), real.acc_noise_mps2,
        real.mocap_noise_m if real.onboard_estimator else 0.0, real.mocap_dropout, float(tilt_on),
        float(dist_on), real.disturbance_tau_s, real.force_noise_n, real.torque_noise_nm,
    )  # fmt: skip


def mocap_lag_ticks(physics_hz: int, real) -> int:
    """The mocap latency in whole physics ticks (0 without the onboard estimator)."""
    return round(real.mocap_latency_s * physics_hz) if real.onboard_estimator else 0


def frame_slots(physics_hz: int, real) -> int:
    """Mocap frames in flight at once: the ring of :attr:`~tornadodrone.env.records.Onboard.frames`."""
    return mocap_lag_ticks(physics_hz, real) // period_ticks(physics_hz) + 1


# ------------------------------------------------------------------ per-episode draws (numpy)
def draw_episode(seeds: np.ndarray, real) -> dict[str, np.ndarray]:
    """The airframe and sensor errors of episodes ``seeds`` (k,): arrays keyed by Onboard field.

    Every draw is a pure function of the episode seed (:mod:`tornadodrone.env.rng`, streams 110-129).
    """
    k = len(seeds)

    def gauss(stream: int, sigma: float, m: int) -> np.ndarray:
        if sigma == 0.0:
            return np.zeros((k, m))
        return sigma * np.stack([rng.normal(seeds, 0, stream + j) for j in range(m)], axis=1)

    tilt = gauss(110, math.radians(real.thrust_tilt_deg), 2)
    spread = gauss(113, real.rotor_spread, 4)
    return {
        "thrust_tilt": np.sin(tilt),
        "rotor_gain": np.sqrt(np.clip(1.0 + spread, 0.5, 1.5)),  # rpm factor: thrust scales by 1 + spread
        "acc_bias": gauss(118, real.acc_bias_mps2, 3),
        "mocap_bias": gauss(122, real.mocap_bias_m, 3),
    }


def stationary_disturbance(seeds: np.ndarray, real) -> np.ndarray:
    """A first draw of the coloured disturbance (k, 6) [N, N m] from its stationary distribution.

    After it, the kernel advances the Ornstein-Uhlenbeck process once per policy step
    (:func:`disturbance_step`): stationary std ``force_noise_n`` per force axis and
    ``torque_noise_nm`` per torque axis, correlation time ``disturbance_tau_s``.
    """
    if real.force_noise_n == 0.0 and real.torque_noise_nm == 0.0:  # off: no draws on every reset
        return np.zeros((len(seeds), 6))
    sigma = np.array((real.force_noise_n,) * 3 + (real.torque_noise_nm,) * 3)
    return sigma * np.stack([rng.normal(seeds, 0, 140 + j) for j in range(6)], axis=1)


# ------------------------------------------------------------------ compiled stages
@njit(cache=True, inline="always", error_model="numpy")
def _mix(z):
    z = (z ^ (z >> np.uint64(30))) * _C1
    z = (z ^ (z >> np.uint64(27))) * _C2
    return z ^ (z >> np.uint64(31))


@njit(cache=True, inline="always", error_model="numpy")
def uniform(seed, counter, stream):
    """:func:`tornadodrone.env.rng.uniform` on [0, 1) for one (seed, counter, stream)."""
    z = _mix(_mix(seed * _GOLDEN + np.uint64(counter) * _STREAM + np.uint64(stream) * _C2))
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True, inline="always", error_model="numpy")
def normal(seed, counter, stream):
    """:func:`tornadodrone.env.rng.normal` for one (seed, counter, stream)."""
    u1 = uniform(seed, counter, stream)
    u2 = uniform(seed, counter, stream + 7919)
    return math.sqrt(-2.0 * math.log1p(-u1)) * math.cos(_TWO_PI * u2)


@njit(cache=True, inline="always", error_model="numpy")
def normal_pair(seed, counter, stream):
    """Two independent standard normals from one Box-Muller pair: ``(normal(...), its sine twin)``."""
    u1 = uniform(seed, counter, stream)
    u2 = uniform(seed, counter, stream + 7919)
    r = math.sqrt(-2.0 * math.log1p(-u1))
    return r * math.cos(_TWO_PI * u2), r * math.sin(_TWO_PI * u2)


@njit(cache=True, inline="always", error_model="numpy")
def predict_update(est, i, ax, ay, az, mx, my, mz, fuse, OB):
    """One estimator period of drone ``i``: predict with acceleration ``a*`` [m/s^2, world], then fuse
    the mocap position ``m*`` [m, world] when ``fuse``. ``est`` (n, 6) is ``[p, v]``, updated in place.
    """
    T = OB.period_s
    h = 0.5 * T * T
    est[i, 0] += est[i, 3] * T + ax * h
    est[i, 1] += est[i, 4] * T + ay * h
    est[i, 2] += est[i, 5] * T + az * h
    est[i, 3] += ax * T
    est[i, 4] += ay * T
    est[i, 5] += az * T
    if fuse:
        rx, ry, rz = mx - est[i, 0], my - est[i, 1], mz - est[i, 2]
        est[i, 0] += OB.gain_p_xy * rx
        est[i, 1] += OB.gain_p_xy * ry
        est[i, 2] += OB.gain_p_z * rz
        est[i, 3] += OB.gain_v_xy * rx
        est[i, 4] += OB.gain_v_xy * ry
        est[i, 5] += OB.gain_v_z * rz


@njit(cache=True, inline="always", error_model="numpy")
def estimator_tick(i, tick, B, OB, px, py, pz, vx, vy, vz):
    """The estimator's work on physics tick ``tick`` of drone ``i`` (true state ``p*``, ``v*``).

    A mocap frame is the pose ``lag_ticks`` before the predict that fuses it: it is taken on the
    ticks ``tick + lag`` that are a multiple of the period, into the ring ``B.frames``. Every
    ``period_ticks`` ticks the IMU is synthesised and the filter predicts and fuses the frame
    taken ``lag`` ticks ago. One integer modulo per tick. ``B`` is the
    :class:`~tornadodrone.env.records.Onboard` record.
    """
    P, L = int(OB.period_ticks), int(OB.lag_ticks)
    frames = B.frames
    m = (tick + L) % P
    if m == 0:  # the pose that the predict L ticks from now will fuse
        s = ((tick + L) // P) % frames.shape[1]
        frames[i, s, 0], frames[i, s, 1], frames[i, s, 2] = px, py, pz
    if m != L % P:  # not a predict tick (tick % P != 0)
        return
    seed = B.seed[i]
    T = OB.period_s
    if tick == 0:  # no period behind the first tick: the drone starts at rest in the estimate's eyes
        ax, ay, az = B.acc_bias[i, 0], B.acc_bias[i, 1], B.acc_bias[i, 2]
    else:
        ax = (vx - B.vel_prev[i, 0]) / T + B.acc_bias[i, 0]
        ay = (vy - B.vel_prev[i, 1]) / T + B.acc_bias[i, 1]
        az = (vz - B.vel_prev[i, 2]) / T + B.acc_bias[i, 2]
    B.vel_prev[i, 0], B.vel_prev[i, 1], B.vel_prev[i, 2] = vx, vy, vz
    s = (tick // P) % frames.shape[1]
    mx = frames[i, s, 0] + B.mocap_bias[i, 0]
    my = frames[i, s, 1] + B.mocap_bias[i, 1]
    mz = frames[i, s, 2] + B.mocap_bias[i, 2]
    sd, sj = OB.acc_noise_mps2, OB.mocap_jitter_m
    if sd > 0.0 or sj > 0.0:
        n0, n1 = normal_pair(seed, tick, STREAM_SENSORS)
        n2, n3 = normal_pair(seed, tick, STREAM_SENSORS + 1)
        n4, n5 = normal_pair(seed, tick, STREAM_SENSORS + 2)
        ax, ay, az = ax + sd * n0, ay + sd * n1, az + sd * n2
        mx, my, mz = mx + sj * n3, my + sj * n4, mz + sj * n5
    fuse = OB.mocap_dropout <= 0.0 or uniform(seed, tick, STREAM_DROPOUT) >= OB.mocap_dropout
    predict_update(B.est, i, ax, ay, az, mx, my, mz, fuse, OB)


@njit(cache=True, inline="always", error_model="numpy")
def disturbance_step(i, tick, n_ticks, dt_s, B, OB):
    """Advance drone ``i``'s Ornstein-Uhlenbeck disturbance ``B.disturbance[i]`` over a policy step of
    ``n_ticks`` physics steps of ``dt_s``, starting at physics tick ``tick`` (which keys its draws)."""
    a = math.exp(-n_ticks * dt_s / OB.dist_tau_s)
    b = math.sqrt(1.0 - a * a)
    d, seed = B.disturbance, B.seed[i]
    for k in range(3):
        z0, z1 = normal_pair(seed, tick, STREAM_DISTURBANCE + k)
        j = 2 * k
        sj0 = OB.force_sigma_n if j < 3 else OB.torque_sigma_nm
        sj1 = OB.force_sigma_n if j + 1 < 3 else OB.torque_sigma_nm
        d[i, j] = a * d[i, j] + b * sj0 * z0
        d[i, j + 1] = a * d[i, j + 1] + b * sj1 * z1


# ------------------------------------------------------------------ battery
def battery_voltage(load: np.ndarray, dt_s: float, start_v: float, real) -> np.ndarray:
    """Battery voltage [V] along a flight: (k,) from the load (k,), total thrust over hover thrust.

    The terminal voltage drops by ``battery_sag_v`` per unit of hover load (internal resistance)
    and the open-circuit voltage by ``battery_discharge_vps`` per second of hover-load flight.
    The firmware's battery compensation scales each PWM by the voltage, so the thrust the
    controller asks for is what the rotors give while no motor saturates; above 3.0 V that
    holds for every command (``thrust(3.0 V) >= THRUST_MAX``), so the voltage is telemetry only.
    """
    used = np.cumsum(load) * dt_s
    return start_v - real.battery_sag_v * load - real.battery_discharge_vps * used


# ------------------------------------------------------------------ offline replay (a logged flight)
def run_estimator(mocap_pos: np.ndarray, acc_world: np.ndarray, params: OnboardParams) -> np.ndarray:
    """The estimator over a logged flight: one predict and update per row.

    Args:
        mocap_pos: (T, 3) [m, world] the pose the drone received, one frame per estimator period
            (NaN rows: lost frames, predicted only).
        acc_world: (T, 3) [m/s^2, world] kinematic acceleration measured over each period (the
            IMU's specific force rotated to the world, plus gravity).
        params: the estimator's constants (``period_s`` the rows' spacing).

    Returns:
        (T, 6) ``[p, v]`` estimate after each row; starts at the first frame, at rest.
    """
    mocap_pos = np.asarray(mocap_pos, dtype=np.float64)
    acc_world = np.asarray(acc_world, dtype=np.float64)
    est = np.zeros((1, 6))
    est[0, :3] = mocap_pos[0]
    out = np.empty((len(mocap_pos), 6))
    _replay(est, mocap_pos, acc_world, params, out)
    return out


@njit(cache=True, error_model="numpy")
def _replay(est, mocap_pos, acc_world, OB, out):
    for t in range(mocap_pos.shape[0]):
        m = mocap_pos[t]
        fuse = math.isfinite(m[0]) and math.isfinite(m[1]) and math.isfinite(m[2])
        a = acc_world[t]
        predict_update(est, 0, a[0], a[1], a[2], m[0], m[1], m[2], fuse, OB)
        out[t] = est[0]
