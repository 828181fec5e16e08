"""The onboard controller as a profile choice: crazyflie-pid through World.step, the rotor lag,
variable physics ticks per policy step, every scenario on either controller, and dsl with no lag
reproducing the episodes of the world before the choice existed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tornadodrone.env import controllers
from tornadodrone.env.world import World
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.profiles import (
    EnvConfig,
    ProfileError,
    StartConfig,
    load_profile,
    parse_profile,
    resolve_profile,
    with_controller,
)

REFERENCE = Path(__file__).parent / "data" / "dsl_reference"
SCENARIOS = ("spl", "lmpl", "cmpl", "ctl", "spl-wd-4500", "spl-wd-8500", "lmpl-wd-4500", "lmpl-wd-8500", "chase",
             "chase-wd-8500")  # fmt: skip


def _fly(controller: str, offset=(0.0, 0.0, 0.0), speed_mps=None, mass_scale=1.0, seconds=5.0, **env):
    """Hover start 1 m beside and 1 m above a static pad; the setpoint steps by ``offset`` [m] or runs at
    ``speed_mps`` (3,). Returns (t_s, displacement (k, 3) [m], status (k,)) after every policy step."""
    start = StartConfig(height_above_pad_m=(1.0, 1.0), radius_m=(1.0, 1.0))
    cfg = EnvConfig(controller=controller, start=start, **env)
    w = World(cfg, n=1, seed=0)
    w.reset(seeds=np.array([3], dtype=np.uint64))
    w.mass[:] *= mass_scale
    p0 = w.pos[0].copy()
    t, d, st = [], [], []
    for k in range(int(seconds * cfg.policy_hz)):
        target = p0 + (np.asarray(offset) if speed_mps is None else np.asarray(speed_mps) * k / cfg.policy_hz)
        w.step(target[None])
        t.append(w.t_s[0])
        d.append(w.pos[0] - p0)
        st.append(w.status[0])
    return np.array(t), np.array(d), np.array(st)


# ----------------------------------------------------------------------------- the profile
def test_controller_picks_its_rate_and_lag_unless_pinned():
    assert (EnvConfig().physics_hz, EnvConfig().motor_tau_s) == (240, 0.0)
    cf = EnvConfig(controller="crazyflie-pid")
    assert (cf.physics_hz, cf.motor_tau_s) == (1000, 0.13)
    spl = load_profile(resolve_profile("spl", "scenarios"))
    assert (spl.env.controller, spl.env.physics_hz) == ("crazyflie-pid", 1000)
    dsl = with_controller(spl, "dsl")
    assert (dsl.env.controller, dsl.env.physics_hz, dsl.env.motor_tau_s) == ("dsl", 240, 0.0)
    pinned = with_controller(parse_profile({"env": {"physics_hz": 2000, "motor_tau_s": 0.05}}), "crazyflie-pid")
    assert (pinned.env.physics_hz, pinned.env.motor_tau_s) == (2000, 0.05)
    with pytest.raises(ProfileError, match="physics_hz a multiple of 500"):
        with_controller(parse_profile({"env": {"physics_hz": 240}}), "crazyflie-pid")
    with pytest.raises(ProfileError, match="--controller pid: env.controller"):
        with_controller(spl, "pid")


def test_ticks_per_step_average_the_exact_rate():
    cfg = EnvConfig(controller="crazyflie-pid")
    ticks = cfg.ticks_per_step(np.arange(300))
    assert set(ticks.tolist()) == {33, 34} and ticks.sum() == 10_000  # 10 s of policy steps, 10 s of ticks
    assert (EnvConfig().ticks_per_step(np.arange(30)) == 8).all()
    w = World(cfg, n=3, seed=0)
    w.reset()
    w.step_k[:] = [0, 1, 2]  # drones at different policy steps take their own number of ticks
    w.step(w.pos.copy())
    assert w.tick.tolist() == [33, 33, 34]


# ----------------------------------------------------------------------------- closed loops through World.step
def test_world_flies_the_profile_controller():
    assert World(EnvConfig(controller="crazyflie-pid")).controller_id == controllers.CRAZYFLIE_PID
    assert World(EnvConfig()).controller_id == controllers.DSL_PID


def test_crazyflie_pid_x_step():
    t, d, st = _fly("crazyflie-pid", offset=(0.5, 0.0, 0.0))
    assert (st == 0).all()
    rise = t[np.argmax(d[:, 0] > 0.45)]
    assert 0.5 < rise < 1.5  # the 1 m/s velocity limit and the 20 deg tilt limit
    assert 0.5 < d[:, 0].max() < 0.6  # a small overshoot
    assert abs(d[-1, 0] - 0.5) < 0.02 and np.abs(d[:, 1:]).max() < 0.05


def test_crazyflie_pid_descent_overshoots():
    t, d, st = _fly("crazyflie-pid", offset=(0.0, 0.0, -0.5), seconds=8.0)
    assert (st == 0).all()
    assert -0.65 < d[:, 2].min() < -0.52  # overshoots the 0.5 m descent (the DSL PID does not)
    assert abs(d[-1, 2] + 0.5) < 0.02  # the slow z integral (ki 0.5) takes ~8 s to undo the overshoot
    _, d_dsl, _ = _fly("dsl", offset=(0.0, 0.0, -0.5))
    assert d_dsl[:, 2].min() > -0.52


def test_crazyflie_pid_trails_a_moving_target_by_a_constant_lag():
    t, d, st = _fly("crazyflie-pid", speed_mps=(0.46, 0.0, 0.0), seconds=5.0)
    assert (st == 0).all()
    lag = 0.46 * t - d[:, 0]
    late = lag[t > 3.0]
    assert 0.1 < late.mean() < 0.4  # no xy position integral: it never catches up
    assert np.ptp(late) < 0.03  # a constant lag, not a growing or closing one


@pytest.mark.parametrize("mass_scale", [0.9, 1.1])
def test_crazyflie_pid_hovers_with_mass_off_by_ten_percent(mass_scale):
    t, d, st = _fly("crazyflie-pid", mass_scale=mass_scale, seconds=6.0)
    assert (st == 0).all()
    assert np.abs(d[:, 2]).max() < 0.12  # the thrust base is wrong by 10 %; the z integral recovers
    assert np.abs(d[t > 5.0, 2]).max() < 0.03 and np.abs(d[:, :2]).max() < 0.02


def test_rotor_lag_is_first_order_and_zero_lag_is_the_command():
    w = World(EnvConfig(controller="crazyflie-pid", motor_tau_s=0.05), n=1)
    w.reset()
    start = w.rpm[0, 0]
    w.step_rpm(np.full((1, 4), start + 1000.0), n_substeps=50)  # 50 ms = one time constant
    assert w.rpm[0, 0] - start == pytest.approx(1000.0 * (1 - np.exp(-1.0)), rel=1e-9)
    assert w.rpm_cmd[0, 0] == start + 1000.0
    w0 = World(EnvConfig(controller="crazyflie-pid", motor_tau_s=0.0), n=1)
    w0.reset()
    w0.step_rpm(np.full((1, 4), 15000.0))
    assert (w0.rpm == 15000.0).all()


# ----------------------------------------------------------------------------- every scenario, either controller
@pytest.fixture(scope="module")
def agent():
    from tornadodrone.policy import BUNDLED_POLICY, Agent

    return Agent.load(BUNDLED_POLICY)


@pytest.fixture(scope="module")
def v1_agent():
    from conftest import V1_POLICY

    from tornadodrone.policy import Agent

    return Agent.load(V1_POLICY)  # the bundled agent when the reference files were written


@pytest.mark.parametrize("controller", ["dsl", "crazyflie-pid"])
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_every_scenario_runs_with_either_controller(scenario, controller, agent):
    from tornadodrone.ekf import EkfPidBaseline

    prof = with_controller(load_profile(resolve_profile(scenario, "scenarios")), controller)
    assert prof.env.physics_hz == {"dsl": 240, "crazyflie-pid": 1000}[controller]
    base = run_scenario(prof, lambda n, dt: EkfPidBaseline(n, dt, prof.baseline), episodes=3, seed=1)
    fitted = agent.fit(prof)
    ours = run_scenario(fitted, lambda n, dt: agent, episodes=3, seed=1)
    for res in (base, ours):
        assert res.summary["episodes"] == 3
        assert set(res.episodes["outcome"]) <= {"success", "crash", "timeout"}
    if scenario == "spl":  # a static pad: both land with both controllers
        assert base.summary["successes"] >= 2 and ours.summary["successes"] >= 2


# ----------------------------------------------------------------------------- dsl, no lag: today's episodes
@pytest.mark.parametrize(
    "kind, scenario, reference",
    [("baseline", "lmpl-wd-8500", "baseline_lmpl-wd-8500_seed7.csv"), ("agent", "cmpl", "agent_cmpl_seed7.csv")],
)
def test_dsl_without_lag_reproduces_the_episodes_before_the_choice(tmp_path, kind, scenario, reference, v1_agent):
    """The baseline's reference was written by ``tornado baseline --scenario S --episodes 4 --seed 7`` on main
    before the controller choice (DSL PID at 240 Hz, instant rotors, whole substeps), with the realism of
    then: extrapolated latency, true pad velocity, no radio delay, exact drone velocity. The agent's was
    rewritten (by this test's run) when actor inference moved to float64: its float32 products depended on
    the CPU's BLAS kernel. Numbers match to 1e-9: the last bits of BLAS products (the Kalman filter, the
    velocity correlation) differ between kernels, the episodes do not."""
    from tornadodrone.ekf import EkfPidBaseline

    prof = with_controller(load_profile(resolve_profile(scenario, "scenarios")), "dsl")
    old_realism = {"latency_model": "extrapolate", "command_latency_s": 0.0, "pad_velocity": "truth",
                   "velocity_tau_s": 0.0, "velocity_noise_mps": 0.0}  # fmt: skip
    real = parse_profile({"env": {"realism": "ideal"}}).env.realism.model_copy(update=old_realism)
    prof = prof.model_copy(update={"env": prof.env.model_copy(update={"realism": real})})
    if kind == "agent":
        prof, make = v1_agent.fit(prof), (lambda n, dt: v1_agent)
    else:
        make = lambda n, dt: EkfPidBaseline(n, dt, prof.baseline)  # noqa: E731
    res = run_scenario(prof, make, episodes=4, seed=7, out_dir=tmp_path / scenario)
    got, want = pd.read_csv(res.folder / "episodes.csv"), pd.read_csv(REFERENCE / reference)
    assert set(got.columns) == set(want.columns) | {"rest_offset_cm"}
    for col in want.columns:  # rest_offset_cm came after the reference
        if got[col].dtype.kind == "f":
            np.testing.assert_allclose(got[col], want[col], rtol=1e-9, atol=1e-12, err_msg=col)
        else:
            assert got[col].fillna("").tolist() == want[col].fillna("").tolist(), col


def test_world_step_is_the_firmware_tick_every_physics_step():
    """World.step through the seam (which skips the unchanged motor mapping on odd ticks) flies exactly
    what calling ``crazyflie_pid_tick`` on every tick flies (static pad, no wind, no lag)."""
    from tornadodrone.env.controllers import crazyflie_pid as cp

    cfg = EnvConfig(controller="crazyflie-pid", motor_tau_s=0.0)
    a, b = World(cfg, n=1, seed=0), World(cfg, n=1, seed=0)
    for w in (a, b):
        w.reset(seeds=np.array([5], dtype=np.uint64))
    target = a.pos + np.array([[0.3, -0.2, 0.1]])
    S, P = cp.new_state(1), cp.default_params()
    tick = 0
    for k in range(15):
        a.step(target)
        for _ in range(int(cfg.ticks_per_step(np.array([k]))[0])):
            rpm = cp.crazyflie_pid_tick(0, tick, S, *target[0], 0.0, *b.pos[0], *b.vel[0], *b.quat[0], *b.omega[0], P)
            b.step_rpm(np.array([rpm]))
            tick += 1
    assert a.tick[0] == tick == 500
    assert np.array_equal(a.pos, b.pos) and np.array_equal(a.quat, b.quat) and np.array_equal(a.rpm, b.rpm)


# ----------------------------------------------------------------------------- the command line
def _one_line_error(result) -> str:
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert result.exit_code == 2 and len(lines) == 1 and "Traceback" not in result.output, result.output
    return lines[0]


def test_controller_override_on_the_command_line(tmp_path):
    import json

    from typer.testing import CliRunner

    from tornadodrone.cli import app

    runner = CliRunner()
    for ctl, hz in (("dsl", 240), ("crazyflie-pid", 1000)):
        out = tmp_path / ctl
        res = runner.invoke(app, ["baseline", "--scenario", "spl", "--episodes", "2", "--controller", ctl,
                                  "--out", str(out)])  # fmt: skip
        assert res.exit_code == 0, res.output
        flown = load_profile(out / "spl" / "profile.yaml")  # the run folder records what flew
        assert (flown.env.controller, flown.env.physics_hz) == (ctl, hz)
        assert json.loads((out / "run.json").read_text())["scenarios"] == ["SPL"]
    assert "--controller pid: env.controller" in _one_line_error(
        runner.invoke(app, ["baseline", "--scenario", "spl", "--controller", "pid"]))
    assert "PyBullet world needs whole physics steps" in _one_line_error(
        runner.invoke(app, ["baseline", "--scenario", "spl", "--episodes", "1", "--physics", "pybullet"]))


def test_baseline_flies_its_crazyflie_pid_tuning_only_under_that_controller():
    lmpl = load_profile(resolve_profile("lmpl", "scenarios"))
    tuned = lmpl.baseline.crazyflie_pid
    assert tuned is not None
    assert (lmpl.baseline.lookahead_s, lmpl.baseline.descend_radius_m, lmpl.baseline.descend_step_m) == (
        tuned.lookahead_s, tuned.descend_radius_m, tuned.descend_step_m)
    dsl = with_controller(lmpl, "dsl").baseline
    default = parse_profile({}).baseline
    assert (dsl.lookahead_s, dsl.descend_radius_m, dsl.descend_step_m) == (
        default.lookahead_s, default.descend_radius_m, default.descend_step_m)
    assert with_controller(with_controller(lmpl, "dsl"), "crazyflie-pid").baseline == lmpl.baseline
