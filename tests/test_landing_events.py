"""The landing state machine (env/contact.py): rules, and the same events in both backends."""

import numpy as np
import pytest
from conftest import place

from tornadodrone.env import contact, records
from tornadodrone.env.bullet import BulletWorld
from tornadodrone.env.world import Crash, Status, World

DT_S = 1 / 240


def _rules(cut_motors: bool = True) -> records.ContactParams:
    return records.contact_params(
        pad_half_m=0.25, pad_height_m=0.5, friction_mu=0.5, arena_m=(3.0, 3.0, 3.0),
        crash_tilt_rad=np.radians(80), land_max_speed_mps=1.0, land_max_tilt_rad=np.radians(30),
        land_dwell_s=0.5, cut_motors=cut_motors,
    )  # fmt: skip


def _events(status=Status.FLYING) -> tuple[records.Events, records.Motors]:
    z = np.zeros
    ev = records.Events(np.array([status], np.int8), z(1, np.int8), z(1), z((1, 3)), z((1, 3)), z(1), z(1), z(1), z(1))
    return ev, records.Motors(z((1, 4)), np.ones(1, np.bool_))


def _step(ev, motors, C, on_top=False, side=False, floor=False, u=0.0, v=0.0, w=0.0125, rv=(0, 0, -0.5),
          up_cos=1.0, pos=(0.0, 0.0, 0.5), cos_pad=1.0, t_s=1.0):  # fmt: skip
    contact.update_events(0, ev, motors, on_top, side, floor, u, v, w, 0.0125, cos_pad, *rv, up_cos, *pos, t_s, DT_S, C)


def test_soft_touchdown_records_and_lands_and_dwell_makes_success():
    ev, motors = _events()
    C = _rules()
    _step(ev, motors, C, on_top=True, u=0.03, v=-0.04, rv=(0.1, 0.0, -0.5), cos_pad=np.cos(0.1), t_s=1.25)
    assert (ev.status[0], ev.crash_code[0]) == (Status.LANDED, Crash.NONE)
    assert ev.td_offset[0] == pytest.approx(0.05)
    assert ev.td_tilt[0] == pytest.approx(0.1)
    assert ev.td_time[0] == 1.25
    np.testing.assert_array_equal(ev.td_rel_vel[0], [0.1, 0.0, -0.5])
    assert not motors.on[0]  # touchdown cuts the motors
    assert ev.dwell_s[0] == DT_S  # the touchdown step counts
    steps = 1
    while ev.status[0] == Status.LANDED and steps < 200:
        _step(ev, motors, C, on_top=True)
        steps += 1
    assert ev.status[0] == Status.SUCCESS
    assert steps in (120, 121)  # 0.5 s at 240 Hz, counted from the touchdown step (float sum)


@pytest.mark.parametrize(
    "kwargs, crash",
    [
        ({"on_top": True, "rv": (0.0, 0.0, -1.5)}, Crash.HARD_LANDING),
        ({"on_top": True, "cos_pad": np.cos(np.radians(40))}, Crash.HARD_LANDING),
        ({"side": True}, Crash.PAD_SIDE),
        ({"floor": True}, Crash.FLOOR),
        ({"up_cos": 0.1}, Crash.TILT),
        ({"pos": (0.0, 3.1, 1.0)}, Crash.ARENA),
    ],
)
def test_flying_crashes(kwargs, crash):
    ev, motors = _events()
    _step(ev, motors, _rules(), **kwargs)
    assert (ev.status[0], ev.crash_code[0]) == (Status.CRASHED, crash)
    assert not motors.on[0]


@pytest.mark.parametrize(
    "kwargs, status, crash",
    [
        ({"on_top": True}, Status.LANDED, Crash.NONE),
        ({"on_top": False, "w": 0.0125 + 0.025}, Status.LANDED, Crash.NONE),  # a bounce under 3 cm
        ({"on_top": False, "w": 0.0125 + 0.031}, Status.CRASHED, Crash.SLID_OFF),  # lifted off: the unified rule
        ({"on_top": True, "u": 0.26}, Status.CRASHED, Crash.SLID_OFF),
        ({"floor": True}, Status.CRASHED, Crash.FLOOR),
        ({"side": True}, Status.CRASHED, Crash.PAD_SIDE),
    ],
)
def test_landed_drone(kwargs, status, crash):
    ev, motors = _events(Status.LANDED)
    _step(ev, motors, _rules(), **kwargs)
    assert (ev.status[0], ev.crash_code[0]) == (status, crash)


def test_without_cut_motors_events_leave_the_motors_on():
    ev, motors = _events()
    _step(ev, motors, _rules(cut_motors=False), floor=True)
    assert ev.status[0] == Status.CRASHED and motors.on[0]


@pytest.fixture
def both(cfg):
    made = []

    def make(pos, pad_pos=(0.0, 0.0, 0.5), vel=(0.0, 0.0, 0.0)):
        pair = (place(World(cfg, n=1), pos, pad_pos, vel), place(BulletWorld(cfg, n=1), pos, pad_pos, vel))
        made.append(pair[1])
        return pair

    yield make
    for b in made:
        b.close()


def _until(world, status, max_steps=240):
    for k in range(max_steps):
        world.step_rpm(np.zeros((1, 4)))
        if world.status[0] != Status.FLYING:
            return k
    raise AssertionError(f"{type(world).__name__} still flying")


def test_same_scripted_touchdown_same_record_in_both_backends(both):
    ours, bullet = both([0.06, -0.03, 0.54], vel=(0.2, 0.0, 0.0))
    steps = [_until(w, Status.LANDED) for w in (ours, bullet)]
    assert abs(steps[0] - steps[1]) <= 1  # PyBullet reports the contact within a step of ours
    for w in (ours, bullet):
        assert (w.status[0], w.crash_code[0]) == (Status.LANDED, Crash.NONE), type(w).__name__
        assert not w.motors_on[0]
    assert bullet.td_offset[0] == pytest.approx(ours.td_offset[0], abs=2e-3)
    # PyBullet reports state after its contact solver has acted: the drone has begun to tip and
    # lost part of its normal speed, so tilt and velocity agree only roughly.
    assert bullet.td_tilt[0] == pytest.approx(ours.td_tilt[0], abs=0.1)
    np.testing.assert_allclose(bullet.td_rel_vel[0, :2], ours.td_rel_vel[0, :2], atol=0.05)
    assert bullet.td_time[0] == pytest.approx(ours.td_time[0], abs=1.01 * ours.dt_s)
    np.testing.assert_allclose(bullet.td_pos[0, :2], ours.td_pos[0, :2], atol=2e-3)
    for w in (ours, bullet):
        w.step_rpm(np.zeros((1, 4)), n_substeps=120)
        assert w.status[0] == Status.SUCCESS, type(w).__name__


def test_landed_drone_lifted_off_is_a_crash_in_both_backends(both):
    for w in both([0.0, 0.0, 0.52]):
        _until(w, Status.LANDED)
        w.step_rpm(np.zeros((1, 4)), n_substeps=5)
        assert w.status[0] == Status.LANDED, type(w).__name__
        w.pos[0, 2] += 0.03  # lifted 3 cm off the pad, rising
        w.vel[0, 2] = 0.5
        if isinstance(w, BulletWorld):
            w._sync_bodies()
        w.step_rpm(np.zeros((1, 4)))
        assert (w.status[0], w.crash_code[0]) == (Status.CRASHED, Crash.SLID_OFF), type(w).__name__
