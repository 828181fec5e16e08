"""The drone's own imperfections: onboard estimator, airframe errors, disturbance, touchdown, named realisms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tornadodrone.env import onboard, physics, rng
from tornadodrone.env.world import Status, World
from tornadodrone.profiles import EnvConfig, ProfileError, RealismConfig, StartConfig, expand_realism, parse_profile

pytestmark = pytest.mark.slow  # the first World of a session compiles the kernel

HOVER = StartConfig(height_above_pad_m=(1.0, 1.0), radius_m=(1.0, 1.0))


def _world(n: int = 1, seed: int = 3, **realism) -> World:
    cfg = EnvConfig(controller="crazyflie-pid", start=HOVER, realism=RealismConfig(**realism))
    w = World(cfg, n=n, seed=0)
    w.reset(seeds=np.arange(seed, seed + n, dtype=np.uint64))
    return w


def _hover(w: World, seconds: float) -> np.ndarray:
    """Hold every drone's start position for ``seconds``; returns the positions (steps, n, 3)."""
    target = w.pos.copy()
    out = []
    for _ in range(int(seconds * w.cfg.policy_hz)):
        w.step(target)
        out.append(w.pos.copy())
    return np.array(out)


# ----------------------------------------------------------------------------- estimator
def test_steady_state_gain_is_the_riccati_fixed_point():
    T = 0.01
    kp, kv = onboard.steady_state_gains(T, 0.5, 0.01)
    assert 0.0 < kp < 1.0 and kv > 0.0
    # One predict and update with those gains leaves the covariance where it started.
    from scipy.linalg import solve_discrete_are

    F, H = np.array([[1, T], [0, 1.0]]), np.array([[1.0, 0.0]])
    Q, R = np.diag([(0.5 * T * T) ** 2, (0.5 * T) ** 2]), np.array([[1e-4]])
    P = solve_discrete_are(F.T, H.T, Q, R)
    K = np.array([[kp], [kv]])
    post = (np.eye(2) - K @ H) @ P
    assert F @ post @ F.T + Q == pytest.approx(P, rel=1e-9)
    # A more precise measurement is trusted more.
    assert onboard.steady_state_gains(T, 0.5, 0.001)[0] > kp


def test_offline_estimator_trails_a_moving_drone_and_holds_a_still_one():
    params = onboard.make_params(1000, RealismConfig(onboard_estimator=True))
    t = np.arange(300) * params.period_s
    pos = np.stack([0.5 * t, np.zeros_like(t), np.ones_like(t)], axis=1)  # 0.5 m/s along x
    est = onboard.run_estimator(pos, np.zeros_like(pos), params)
    assert est[-1, 3] == pytest.approx(0.5, abs=1e-3)  # the velocity is found from positions alone
    assert est[-1, 0] == pytest.approx(pos[-1, 0], abs=1e-3)
    still = onboard.run_estimator(np.ones((50, 3)), np.zeros((50, 3)), params)
    assert np.abs(still[:, :3] - 1.0).max() == 0.0 and np.abs(still[:, 3:]).max() == 0.0
    lost = pos.copy()
    lost[100:] = np.nan  # frames lost: the filter predicts on
    est_lost = onboard.run_estimator(lost, np.zeros_like(pos), params)
    assert est_lost[-1, 0] == pytest.approx(pos[-1, 0], abs=1e-2)  # 2 s on the last velocity estimate


def test_kernel_estimator_is_the_offline_filter_on_the_same_frames():
    real = {"onboard_estimator": True, "mocap_latency_s": 0.01}
    w = _world(**real)
    target = w.pos + [0.3, -0.2, 0.1]
    params, T = w.params.onboard, int(w.params.onboard.period_ticks)
    lag = round(0.01 * w.cfg.physics_hz)
    pos, vel, est = [w.pos.copy()], [w.vel.copy()], []
    for _ in range(60):  # policy steps of 33-34 ticks: step tick by tick to see every estimator period
        for _ in range(w.cfg.ticks_per_step(w.step_k)[0]):
            w.target[:] = target
            physics.step_drones(1, w.controller_id, w.arrays(), w.params)
            pos.append(w.pos.copy())
            vel.append(w.vel.copy())
            est.append(w.onboard.est.copy())
        w.step_k += 1
    pos, vel = np.array(pos)[:, 0], np.array(vel)[:, 0]  # row k: the state at tick k
    ticks = np.arange(0, len(pos) - 1, T)
    frames = np.array([pos[max(0, k - lag)] for k in ticks])
    acc = np.array([(vel[k] - vel[k - T]) / params.period_s if k else np.zeros(3) for k in ticks])
    offline = onboard.run_estimator(frames, acc, params)
    kernel = np.array(est)[ticks, 0]  # after tick k's estimator period
    assert kernel == pytest.approx(offline, abs=1e-9)
    assert np.abs(kernel[:, :3] - frames).max() > 1e-3  # it is a filter, not the frames


def test_the_controller_flies_on_the_estimate():
    # A mocap origin bias moves the drone: it holds its estimate, not itself, at the setpoint.
    w = _world(onboard_estimator=True, mocap_bias_m=0.02)
    bias = w.onboard.mocap_bias[0].copy()
    assert np.linalg.norm(bias) > 0.005
    start = w.pos[0].copy()
    _hover(w, 6.0)
    assert w.pos[0] == pytest.approx(start - bias, abs=2e-3)
    ideal = _world()
    _hover(ideal, 6.0)
    assert ideal.pos[0] == pytest.approx(start, abs=1e-3)


def test_noise_is_the_counter_rng_and_an_episode_does_not_depend_on_its_batch():
    seeds = np.array([5, 9, 123], dtype=np.uint64)
    for stream in (onboard.STREAM_SENSORS, onboard.STREAM_DISTURBANCE):
        ref = rng.normal(seeds, 40, stream)
        assert [onboard.normal(s, 40, stream) for s in seeds] == pytest.approx(ref, abs=1e-12)
        assert [onboard.normal_pair(s, 40, stream)[0] for s in seeds] == pytest.approx(ref, abs=1e-12)
    twins = np.array([onboard.normal_pair(np.uint64(s), k, 7) for s in range(200) for k in range(50)])
    assert abs(np.corrcoef(twins.T)[0, 1]) < 0.05 and twins.std(axis=0) == pytest.approx([1.0, 1.0], abs=0.03)
    real = {"onboard_estimator": True, "mocap_latency_s": 0.008, "acc_noise_mps2": 0.5, "mocap_noise_m": 0.001,
            "mocap_dropout": 0.1, "thrust_tilt_deg": 1.0, "rotor_spread": 0.03, "force_noise_n": 0.005}
    one = _world(n=1, seed=9, **real)
    three = _world(n=3, seed=8, **real)  # seeds 8, 9, 10: drone 1 is the same episode
    a, b = _hover(one, 2.0), _hover(three, 2.0)
    assert np.array_equal(a[:, 0], b[:, 1])
    assert not np.array_equal(b[:, 0], b[:, 1])


# ----------------------------------------------------------------------------- the drone's own errors
def test_ideal_drone_hovers_still_and_a_real_one_does_not():
    still = _hover(_world(n=4), 5.0)[-60:, :, :2]
    assert np.abs(still - still[-1]).max() < 1e-6
    calibrated = RealismConfig.model_validate(expand_realism("calibrated"))
    real = {k: v for k, v in calibrated.model_dump().items() if k in RealismConfig.model_fields}
    moving = _hover(_world(n=4, **real), 5.0)[-60:, :, :2]
    rms_mm = 1000 * np.sqrt(((moving - moving.mean(axis=0)) ** 2).mean())
    assert 0.5 < rms_mm < 20.0


def test_a_tilted_thrust_axis_pushes_the_drone_off_until_the_integrator_catches_up():
    w = _world(n=16, thrust_tilt_deg=1.0)
    tilt = np.degrees(np.arcsin(np.abs(w.onboard.thrust_tilt))).max(axis=1)
    start = w.pos[:, :2].copy()
    xy = _hover(w, 30.0)[:, :, :2]
    off = np.linalg.norm(xy - start, axis=2)
    big = tilt > 0.8
    assert big.any()
    assert off[: 5 * 30, big].max(axis=0).min() > 0.005  # centimetres at first
    assert (off[-1, big] < 0.5 * off[: 5 * 30, big].max(axis=0)).all()  # the velocity integrator removes it


def test_the_disturbance_is_a_stationary_coloured_process():
    w = _world(n=2000, force_noise_n=0.004, torque_noise_nm=1e-5, disturbance_tau_s=0.3)
    dt = 1 / w.cfg.policy_hz
    trace = []
    for _ in range(60):
        w.step(w.pos.copy())
        trace.append(w.onboard.disturbance.copy())
    trace = np.array(trace)
    assert trace[:, :, :3].std() == pytest.approx(0.004, rel=0.05)
    assert trace[:, :, 3:].std() == pytest.approx(1e-5, rel=0.05)
    lag = 9  # 0.3 s: the correlation falls to 1/e
    corr = np.mean(trace[:-lag, :, 0] * trace[lag:, :, 0]) / np.mean(trace[:, :, 0] ** 2)
    assert corr == pytest.approx(math.exp(-lag * dt / 0.3), abs=0.05)


def test_every_new_term_off_is_the_ideal_world_bit_for_bit():
    zero = {"onboard_estimator": False, "mocap_latency_s": 0.02, "thrust_tilt_deg": 0.0, "rotor_spread": 0.0,
            "force_noise_n": 0.0, "torque_noise_nm": 0.0, "acc_noise_mps2": 0.7, "restitution": 0.0,
            "motor_cut_delay_s": 0.0, "battery_sag_v": 0.3, "name": "zero"}  # estimator off: its noise is unused
    a, b = _world(n=3), _world(n=3, **zero)
    assert np.array_equal(_hover(a, 2.0), _hover(b, 2.0))


# ----------------------------------------------------------------------------- touchdown
def _drop(realism: dict, vz: float = -0.3, seconds: float = 1.5) -> World:
    """A drone just above a still pad, falling at ``vz`` with its motors off (a cut), then ``seconds``."""
    cfg = EnvConfig(controller="crazyflie-pid", start=StartConfig(height_above_pad_m=(0.05, 0.05), radius_m=(0.0, 0.0)),
                    realism=RealismConfig(**realism))  # fmt: skip
    w = World(cfg, n=1, seed=0)
    w.reset(seeds=np.array([1], dtype=np.uint64))
    w.vel[0] = [0.2, 0.0, vz]
    w.motors_on[:] = False
    zs = []
    for _ in range(int(seconds * cfg.physics_hz)):  # tick by tick: a bounce lasts tens of ms
        physics.step_drones(1, w.controller_id, w.arrays(), w.params)
        zs.append(w.pos[0, 2] - w.pad.pos[0, 2])
    w.z_trace = np.array(zs)
    return w


def test_touchdown_bounces_with_restitution_and_records_the_rest_offset():
    w = _drop({"restitution": 0.5})
    z = w.z_trace
    first = np.argmax(z < 0.0126)
    assert z[first:].max() > z[first] + 0.002  # it bounced (0.3 m/s back up: about 5 mm)
    assert w.status[0] == Status.SUCCESS
    assert w.rest_offset[0] > w.td_offset[0] + 0.005  # it slid on after the first contact
    dead = _drop({"restitution": 0.0})
    assert dead.z_trace[np.argmax(dead.z_trace < 0.0126):].max() < dead.z_trace.min() + 1e-4
    assert dead.rest_offset[0] > dead.td_offset[0]  # friction takes a while to stop a 0.2 m/s slide


def test_the_motor_cut_waits_for_the_mocap_to_see_the_touchdown():
    cfg = EnvConfig(controller="crazyflie-pid", start=StartConfig(height_above_pad_m=(0.3, 0.3), radius_m=(0.0, 0.0)),
                    realism=RealismConfig(motor_cut_delay_s=0.05))  # fmt: skip
    w = World(cfg, n=1, seed=0)
    w.reset(seeds=np.array([1], dtype=np.uint64))
    on_after_touchdown = []
    for _ in range(90):
        w.step(w.pad.pos + [0.0, 0.0, -0.05])
        if w.status[0] != Status.FLYING:
            on_after_touchdown.append((w.t_s[0] - w.td_time[0], bool(w.motors_on[0])))
    assert on_after_touchdown and w.status[0] == Status.SUCCESS
    assert all(not on for dt, on in on_after_touchdown if dt > 0.051)
    assert any(on for dt, on in on_after_touchdown if dt < 0.05)


# ----------------------------------------------------------------------------- named realisms
def test_named_realisms_load_and_override():
    ideal = parse_profile({"env": {"realism": "ideal"}}).env.realism
    assert ideal.name == "ideal" and not ideal.onboard_estimator and ideal.latency_s == 0.01
    cal = parse_profile({"env": {"realism": "calibrated"}}).env.realism
    assert cal.name == "calibrated" and cal.onboard_estimator
    custom = parse_profile({"env": {"realism": {"base": "calibrated", "force_noise_n": 0.0}}}).env.realism
    assert custom.force_noise_n == 0.0 and custom.onboard_estimator
    with pytest.raises(ProfileError, match="no such realism 'gritty'"):
        parse_profile({"env": {"realism": "gritty"}})
    with pytest.raises(ProfileError, match="env.realism.thrust_tilt_deg"):
        parse_profile({"env": {"realism": {"base": "ideal", "thrust_tilt_deg": -1}}})


def test_every_scenario_flies_the_calibrated_realism():
    from tornadodrone.profiles import load_profile, resolve_scenarios

    for path in resolve_scenarios("all"):
        assert load_profile(path).env.realism.name == "calibrated", path
