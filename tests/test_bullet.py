"""PyBullet world: parity with the numpy world, and the same events."""

import numpy as np
import pytest
from conftest import place

from tornadodrone.env import crazyflie as cf
from tornadodrone.env.bullet import BulletWorld
from tornadodrone.env.world import Crash, Status, World

PARITY_TOL_M = 1e-3  # over 2 s of free flight, ~0.8 m travelled


@pytest.fixture
def worlds(cfg):
    made = []

    def make(pos, pad_pos=(2.0, 2.0, 0.5)):
        pair = (place(World(cfg, n=1), pos, pad_pos), place(BulletWorld(cfg, n=1), pos, pad_pos))
        made.append(pair[1])
        return pair

    yield make
    for b in made:
        b.close()


def test_same_rpm_sequence_gives_same_trajectory(worlds):
    ours, bullet = worlds([0, 0, 1.0])
    t = np.arange(480) / 240
    wobble = np.stack([np.sin(3 * t + k) for k in range(4)], axis=1)
    rpm = cf.HOVER_RPM * (1 + 0.01 * np.sin(2 * t)[:, None] + 3e-4 * wobble)
    worst = 0.0
    for k in range(len(t)):
        ours.step_rpm(rpm[k : k + 1])
        bullet.step_rpm(rpm[k : k + 1])
        worst = max(worst, np.abs(ours.pos - bullet.pos).max())
    assert np.linalg.norm(ours.pos[0] - [0, 0, 1.0]) > 0.5  # it really flew somewhere
    assert worst < PARITY_TOL_M
    np.testing.assert_allclose(ours.rpy, bullet.rpy, atol=2e-3)


def test_pid_flights_agree(worlds):
    ours, bullet = worlds([0, 0, 1.0])
    target = np.array([[0.3, -0.2, 1.2]])
    for _ in range(60):
        ours.step(target)
        bullet.step(target)
    assert np.abs(ours.pos - bullet.pos).max() < 2e-3


@pytest.mark.parametrize(
    "pos, pad_pos, status, crash",
    [
        ([0.05, 0.0, 0.53], (0, 0, 0.5), Status.SUCCESS, Crash.NONE),
        ([0.0, 0.0, 1.5], (0, 0, 0.5), Status.CRASHED, Crash.HARD_LANDING),
        ([1.0, 1.0, 0.3], (0, 0, 0.5), Status.CRASHED, Crash.FLOOR),
    ],
)
def test_touchdown_and_crash_detected_in_both(worlds, pos, pad_pos, status, crash):
    for w in worlds(pos, pad_pos):
        w.step_rpm(np.zeros((1, 4)), n_substeps=240)
        assert (w.status[0], w.crash_code[0]) == (status, crash), type(w).__name__


def test_baseline_lands_in_pybullet_and_episodes_do_not_collide():
    from tornadodrone.ekf import EkfPidBaseline
    from tornadodrone.evaluation.runner import run_scenario
    from tornadodrone.profiles import load_profile, resolve_scenarios, with_controller

    prof = with_controller(load_profile(resolve_scenarios("spl")[0]), "dsl")  # PyBullet: whole ticks per step
    r = run_scenario(prof, lambda n, dt: EkfPidBaseline(n, dt, prof.baseline), episodes=6, seed=3,
                     make_world=BulletWorld)  # fmt: skip
    assert (r.episodes["outcome"] == "success").all()  # 6 pads within 0.5 m of the origin overlap
    assert r.summary["precision_cm"]["mean"] < 5.0


def test_gui_needs_pybullet_physics():
    from typer.testing import CliRunner

    from tornadodrone.cli import app

    res = CliRunner().invoke(app, ["baseline", "--scenario", "spl", "--gui"])
    assert res.exit_code == 2 and "--physics pybullet" in res.output


def test_a_refused_pybullet_run_says_one_line_not_pybullets_build_time_too(tmp_path):
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "tornadodrone.cli", "baseline", "--scenario", "spl", "--episodes",
                           "1", "--physics", "pybullet", "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: --physics pybullet"), proc.stderr
