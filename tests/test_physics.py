"""Physics of the numpy world: hover, free fall, PID, contact, wind, pad motion."""

import os

import numpy as np
import pytest
from conftest import place

from tornadodrone.env import crazyflie as cf
from tornadodrone.env import physics, wind
from tornadodrone.env.world import Crash, Status, World
from tornadodrone.profiles import EnvConfig, ImpellerConfig, PadConfig, TrainingWindConfig, WindConfig


def test_derived_constants_match_design():
    assert cf.HOVER_RPM == pytest.approx(14468, abs=2)
    assert cf.MAX_RPM == pytest.approx(21703, abs=5)
    assert cf.MAX_THRUST_N == pytest.approx(0.595, abs=0.001)
    assert cf.GROUND_EFFECT_H_CLIP_M == pytest.approx(0.0378, abs=1e-4)


def test_hover_rpm_holds_altitude(cfg):
    w = place(World(cfg, n=1), [0, 0, 1.5])
    w.step_rpm(np.full((1, 4), cf.HOVER_RPM), n_substeps=480)
    # The floor's ground effect at 1.5 m still adds 1.7e-4 of thrust: ~3 mm over 2 s.
    assert np.abs(w.pos[0] - [0, 0, 1.5]).max() < 5e-3
    assert np.abs(w.vel[0]).max() < 5e-3


def test_free_fall_matches_g(cfg):
    w = place(World(cfg, n=1), [0, 0, 2.5])
    n = 120  # 0.5 s
    w.step_rpm(np.zeros((1, 4)), n_substeps=n)
    t = n * w.dt_s
    assert w.vel[0, 2] == pytest.approx(-cf.GRAVITY_MPS2 * t, rel=1e-9)
    # semi-implicit Euler: z = z0 - g dt^2 n (n + 1) / 2
    assert w.pos[0, 2] == pytest.approx(2.5 - cf.GRAVITY_MPS2 * w.dt_s**2 * n * (n + 1) / 2, abs=1e-9)
    assert w.pos[0, 2] == pytest.approx(2.5 - 0.5 * cf.GRAVITY_MPS2 * t**2, abs=0.011)


@pytest.mark.parametrize("axis, step_m", [(0, 0.5), (1, -0.5), (2, 0.4)])
def test_pid_settles_to_step_with_bounded_overshoot(cfg, axis, step_m):
    w = place(World(cfg, n=1), [0, 0, 1.2])
    target = w.pos.copy()
    target[0, axis] += step_m
    trace = []
    for _ in range(8 * cfg.policy_hz):
        w.step(target)
        trace.append(w.pos[0, axis])
    trace = np.array(trace) * np.sign(step_m)
    start = 1.2 if axis == 2 else 0.0
    overshoot = trace.max() - (start * np.sign(step_m) + abs(step_m))
    assert overshoot < 0.15 * abs(step_m)
    assert abs(w.pos[0, axis] - target[0, axis]) < 0.02
    assert np.abs(w.vel[0]).max() < 0.02


def test_ground_effect_adds_lift_near_floor_and_pad(cfg):
    high = place(World(cfg, n=1), [0, 0, 1.5])
    low = place(World(cfg, n=1), [0, 0, 0.05])
    over_pad = place(World(cfg, n=1), [0, 0, 0.55], pad_pos=(0, 0, 0.5))
    for w in (high, low, over_pad):
        w.step_rpm(np.full((1, 4), cf.HOVER_RPM), n_substeps=12)
    assert low.vel[0, 2] > 0.05 and over_pad.vel[0, 2] > 0.05
    assert abs(high.vel[0, 2]) < 1e-3
    assert low.vel[0, 2] == pytest.approx(over_pad.vel[0, 2], rel=1e-6)  # same height above a surface


def test_drone_dropped_on_pad_rests_and_lands(cfg):
    w = place(World(cfg, n=1), [0.1, -0.05, 0.53], pad_pos=(0, 0, 0.5))
    w.step_rpm(np.zeros((1, 4)), n_substeps=240)
    resting_z = 0.5 + cf.COLLISION_HEIGHT_M / 2
    assert w.pos[0, 2] == pytest.approx(resting_z, abs=1e-6)
    assert np.abs(w.vel[0]).max() < 1e-9
    assert w.status[0] == Status.SUCCESS
    assert w.td_offset[0] == pytest.approx(np.hypot(0.1, 0.05), abs=1e-3)


def test_hard_landing_and_floor_and_pad_side_are_crashes(cfg):
    w = World(cfg, n=3)
    place(w, [0, 0, 1.5], pad_pos=(0, 0, 0.5))
    w.pos[1] = [2.5, 0, 0.5]  # over the floor
    w.pos[2] = [-0.4, 0, 0.3]  # beside the pad, flying into it
    w.vel[2] = [1.0, 0, 0]
    w.step_rpm(np.zeros((3, 4)), n_substeps=240)
    assert list(w.status) == [Status.CRASHED] * 3
    assert list(w.crash_code) == [Crash.HARD_LANDING, Crash.FLOOR, Crash.PAD_SIDE]
    # never through the pad or the floor
    assert w.pos[0, 2] >= 0.5 and w.pos[1, 2] > 0 and w.pos[2, 0] <= -0.25 - cf.COLLISION_RADIUS_M + 1e-9


def test_landed_drone_is_carried_by_moving_pad(cfg):
    w = place(World(cfg, n=1), [0, 0, 0.52], pad_pos=(0, 0, 0.5))
    w.pad.vel[:] = [0.2, 0.0, 0.0]
    w.step_rpm(np.zeros((1, 4)), n_substeps=120)
    slip = w.pos[0, 0] - w.pad.pos[0, 0]  # friction needs ~0.04 s to bring it up to speed
    w.step_rpm(np.zeros((1, 4)), n_substeps=120)
    assert w.vel[0, 0] == pytest.approx(0.2, abs=1e-6)
    assert -0.02 < slip < 0
    assert w.pos[0, 0] - w.pad.pos[0, 0] == pytest.approx(slip, abs=1e-9)


def test_tilt_beyond_limit_is_a_crash(cfg):
    w = place(World(cfg, n=1), [0, 0, 1.5])
    w.step_rpm(np.array([[cf.MAX_RPM, cf.MAX_RPM, 0.5 * cf.HOVER_RPM, 0.5 * cf.HOVER_RPM]]), n_substeps=120)
    assert w.status[0] == Status.CRASHED and w.crash_code[0] == Crash.TILT


def test_training_wind_statistics_match_paper_eq_1_2():
    tw = TrainingWindConfig()
    seeds = np.arange(20000, dtype=np.uint64)
    windy = wind.draw_windy(seeds, tw)
    assert windy.mean() == pytest.approx(0.2, abs=0.01)
    forces = np.stack([wind.training_force(seeds, k, windy, tw) for k in range(50)])  # (steps, n, 3)
    on = np.abs(forces).sum(axis=2) > 0
    assert not on[:, ~windy].any()
    assert on[:, windy].mean() == pytest.approx(0.2, abs=0.01)
    comps = forces[on]
    assert np.abs(comps).max() <= 0.005
    assert comps.mean() == pytest.approx(0.0, abs=1e-4)
    assert comps.var() == pytest.approx(0.005**2 / 3, rel=0.05)  # uniform on [-F, F]


def test_jet_force_grows_with_rpm_squared_and_decays():
    def force(p, rpm=8500.0):
        return np.array(physics.jet_force(*p, 0.3, 0, 0, -1, 0, 0, rpm, 0.2, 8500.0, 0.032, 0.22))

    centre = force((0.0, 0, 0))
    assert centre[0] < 0 and centre[1] == centre[2] == 0
    assert force((0.0, 0, 0), 4250.0)[0] == pytest.approx(centre[0] / 4)
    assert abs(force((-0.3, 0, 0))[0]) < abs(centre[0])  # farther along the axis
    assert abs(force((0.0, 0, 0.1))[0]) < abs(centre[0])  # off the axis
    assert np.all(force((0.5, 0, 0)) == 0)  # behind the nozzle


def test_impeller_pushes_a_hovering_drone_downstream():
    cfg = EnvConfig(wind=WindConfig(impeller=ImpellerConfig(rpm=8500)))
    w = World(cfg, n=1)
    w.reset()
    place(w, [0, 0, 0.56], pad_pos=(0, 0, 0.5))
    hold = w.pos.copy()
    for _ in range(30):
        w.step(hold)
    assert w.wind_force[0, 0] > 0.005  # nozzle at azimuth 180 deg blows towards +x
    assert w.pos[0, 0] > 0.01


@pytest.mark.parametrize("motion", ["linear", "curved", "complex"])
def test_pad_velocity_bounded_and_moving(motion):
    cfg = EnvConfig(pad=PadConfig(motions=[motion], tilt_max_deg=15.0))
    w = World(cfg, n=256, seed=1)
    w.reset()
    speeds, tilts = [], []
    for _ in range(cfg.max_policy_steps):
        w.step(w.pos.copy())
        speeds.append(np.abs(w.pad.vel).max(axis=1))
        tilts.append(np.degrees(np.arccos(np.clip(w.pad.rot[:, 2, 2], -1, 1))))
    speeds = np.array(speeds)
    assert speeds.max() <= 0.46 + 1e-12
    assert speeds.mean() > 0.05
    assert np.linalg.norm(w.pad.pos[:, :2], axis=1).max() < 2.0  # stays in the arena
    if motion == "complex":
        assert 1.0 < np.max(tilts) <= 15.0 * np.sqrt(2) + 1e-6


def test_episode_is_a_function_of_its_seed_not_of_its_batch(seeds):
    windy = WindConfig(training=TrainingWindConfig(episode_prob=1.0))
    cfg = EnvConfig(pad=PadConfig(motions=["linear", "complex"]), wind=windy)
    alone, batch = World(cfg, n=1), World(cfg, n=5)
    alone.reset(seeds=seeds(42))
    batch.reset(seeds=seeds(1, 2, 42, 3, 4))
    rng = np.random.default_rng(0)
    for _ in range(90):
        a = rng.uniform(-0.1, 0.1, (5, 3))
        alone.step(alone.pos + a[2:3])
        batch.step(batch.pos + a)
    np.testing.assert_array_equal(alone.pos[0], batch.pos[2])
    np.testing.assert_array_equal(alone.pad.pos[0], batch.pad.pos[2])


def test_parallel_kernel_equals_serial(seeds):
    cfg = EnvConfig(pad=PadConfig(motions=["static", "linear", "curved", "complex"]))
    n = physics.PARALLEL_MIN_DRONES + 44
    big = World(cfg, n=n)
    big.reset(seeds=np.arange(n, dtype=np.uint64))
    small = World(cfg, n=50)
    small.reset(seeds=np.arange(50, dtype=np.uint64))
    for _ in range(60):
        big.step(big.pos + [0.05, 0.0, -0.05])
        small.step(small.pos + [0.05, 0.0, -0.05])
    np.testing.assert_array_equal(big.pos[:50], small.pos)
    np.testing.assert_array_equal(big.status[:50], small.status)


def test_rebinding_a_world_array_reaches_the_kernel(cfg):
    w = place(World(cfg, n=1), [0, 0, 1.5])
    w.step_rpm(np.full((1, 4), cf.HOVER_RPM))  # the kernel's records are built and kept
    w.vel = np.array([[1.0, 0.0, 0.0]])  # rebound, not written into
    w.step_rpm(np.full((1, 4), cf.HOVER_RPM), n_substeps=24)
    assert w.pos[0, 0] == pytest.approx(0.1, abs=2e-3)


def test_training_keeps_its_torch_threads_when_the_parallel_kernel_runs():
    """Starting numba's OpenMP threads reset torch's count to every core (10x slower sweeps)."""
    import subprocess
    import sys

    code = (
        "import numpy as np, torch\n"
        "from tornadodrone.env import physics\n"
        "from tornadodrone.env.vec_env import TornadoVecEnv\n"
        "from tornadodrone.policy.train import build_model\n"
        "from tornadodrone.profiles import Profile, TrainConfig\n"
        "n = physics.PARALLEL_MIN_DRONES + 4\n"
        "prof = Profile(train=TrainConfig(n_envs=n, buffer_size=1000, torch_threads=1))\n"
        "env = TornadoVecEnv(prof.env, n)\n"
        "build_model(prof, env, 0, None)\n"
        "env.reset()\n"
        "env.step(np.zeros((n, 3)))  # the parallel kernel runs\n"
        "print(torch.get_num_threads())\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}  # make test sets it to 1
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env=env).stdout.split()  # fmt: skip
    assert out[-1] == "1", out
