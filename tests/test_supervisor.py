"""The flight supervisor as a pure function: one test per row of the safety table (docs/flight.md)."""

import math

import numpy as np
import pytest

from tornadodrone.errors import ExitCode
from tornadodrone.link.clock import FakeClock
from tornadodrone.link.supervisor import (
    Action,
    Fence,
    Limits,
    Phase,
    Situation,
    finite_frame,
    safe_target,
    supervise,
    tilt_deg,
)

FENCE = Fence(np.array([-2.5, -2.5, -0.1]), np.array([2.5, 2.5, 2.5]))
LIM = Limits(link_silent_s=0.3, mocap_stale_s=0.1, hold_before_land_s=0.5, tilt_limit_deg=45.0, max_flight_s=40.0,
             fence=FENCE, pad_half_m=0.25, touchdown_height_m=0.035)  # fmt: skip
PAD = np.array([0.5, 0.0, 0.5])


def situation(now_s=10.0, **kw) -> Situation:
    """A healthy agent-phase situation at ``now_s``: fresh log and mocap, level, over the arena."""
    base = dict(now_s=now_s, phase=Phase.AGENT, last_log_s=now_s - 0.01, last_mocap_s=now_s - 0.01,
                drone_pos_m=np.array([0.0, 0.0, 1.0]), pad_pos_m=PAD, rpy_rad=np.zeros(3), agent_since_s=now_s - 5)
    base.update(kw)
    return Situation(**base)


def test_healthy_flight_continues():
    assert supervise(situation(), LIM).action is Action.CONTINUE


def test_silent_link_aborts_after_exactly_link_silent_s():
    clock = FakeClock(10.0)
    last_log = clock.now()
    clock.advance(0.29)
    assert supervise(situation(clock.now(), last_log_s=last_log), LIM).action is Action.CONTINUE
    clock.advance(0.02)  # two loop periods later
    d = supervise(situation(clock.now(), last_log_s=last_log), LIM)
    assert d.action is Action.ABORT and d.exit_code is ExitCode.LINK_LOST and "silent for 310 ms" in d.reason


def test_stale_mocap_holds_then_lands_after_hold_before_land_s():
    clock = FakeClock(10.0)
    last_frame = clock.now()
    clock.advance(0.09)
    assert supervise(situation(clock.now(), last_mocap_s=last_frame), LIM).action is Action.CONTINUE
    clock.advance(0.02)
    d = supervise(situation(clock.now(), last_mocap_s=last_frame), LIM)
    assert d.action is Action.HOLD and d.exit_code is ExitCode.MOCAP_LOST
    hold_since = clock.now()

    def held(dt_s):
        clock.advance(dt_s)
        return supervise(situation(clock.now(), last_mocap_s=last_frame, hold_since_s=hold_since), LIM)

    assert held(0.49).action is Action.HOLD
    d = held(0.02)
    assert d.action is Action.LAND and d.exit_code is ExitCode.MOCAP_LOST


@pytest.mark.parametrize("pos", [(2.6, 0, 1), (0, -2.51, 1), (0, 0, 2.6), (0, 0, -0.2), (math.nan, 0, 1)])
def test_geofence_breach_lands(pos):
    d = supervise(situation(drone_pos_m=np.array(pos, float)), LIM)
    assert d.action is Action.LAND and d.exit_code is ExitCode.GEOFENCE and d.reason.startswith("geofence")


def test_geofence_applies_during_takeoff_too():
    d = supervise(situation(phase=Phase.TAKEOFF, agent_since_s=None, drone_pos_m=np.array([3.0, 0, 1])), LIM)
    assert d.exit_code is ExitCode.GEOFENCE


@pytest.mark.parametrize("rpy", [(math.radians(46), 0, 0), (0, math.radians(-46), 0), (math.nan, 0, 0)])
def test_tilt_beyond_the_limit_cuts(rpy):
    d = supervise(situation(rpy_rad=np.array(rpy)), LIM)
    assert d.action is Action.CUT and d.exit_code is ExitCode.TILT


def test_tilt_at_44_degrees_flies_on():
    assert supervise(situation(rpy_rad=np.array([math.radians(44), 0, 0])), LIM).action is Action.CONTINUE
    assert tilt_deg(math.radians(30), math.radians(30)) == pytest.approx(41.41, abs=0.01)


def test_signal_lands_and_second_signal_is_an_emergency_stop():
    d = supervise(situation(stop_signal="signal SIGTERM"), LIM)
    assert d.action is Action.LAND and d.exit_code is ExitCode.INTERRUPTED and d.reason == "signal SIGTERM"
    d = supervise(situation(stop_signal="signal SIGINT", emergency=True), LIM)
    assert d.action is Action.EMERGENCY_STOP and d.exit_code is ExitCode.EMERGENCY_STOP


def test_emergency_stop_wins_over_everything():
    s = situation(emergency=True, last_log_s=-math.inf, rpy_rad=np.array([1.5, 0, 0]),
                  drone_pos_m=np.array([9.0, 0, 1]))
    assert supervise(s, LIM).action is Action.EMERGENCY_STOP


def test_non_finite_agent_output_lands():
    d = supervise(situation(nonfinite="target"), LIM)
    assert d.action is Action.LAND and d.exit_code is ExitCode.FLIGHT_ENDED and "non-finite" in d.reason


def test_no_landing_within_max_flight_s_lands():
    assert supervise(situation(100.0, agent_since_s=60.0), LIM).action is Action.CONTINUE
    d = supervise(situation(100.0, agent_since_s=59.99), LIM)
    assert d.action is Action.LAND and d.exit_code is ExitCode.FLIGHT_ENDED


def test_touchdown_on_the_pad_cuts_with_exit_0():
    on = PAD + [0.1, -0.2, 0.02]
    d = supervise(situation(drone_pos_m=on), LIM)
    assert d.action is Action.CUT and d.exit_code is ExitCode.OK
    assert supervise(situation(drone_pos_m=PAD + [0.3, 0, 0.02]), LIM).action is Action.CONTINUE  # beside the pad
    assert supervise(situation(drone_pos_m=on, phase=Phase.TAKEOFF, agent_since_s=None), LIM).action is Action.CONTINUE


def test_while_landing_only_the_hard_limits_apply():
    land = dict(phase=Phase.LANDING, agent_since_s=None)
    quiet = situation(**land, stop_signal="signal SIGINT", drone_pos_m=np.array([9.0, 0, 1]), last_mocap_s=0.0)
    assert supervise(quiet, LIM).action is Action.CONTINUE
    assert supervise(situation(**land, emergency=True), LIM).action is Action.EMERGENCY_STOP
    assert supervise(situation(**land, last_log_s=0.0), LIM).action is Action.ABORT
    assert supervise(situation(**land, rpy_rad=np.array([1.0, 0, 0])), LIM).action is Action.CUT


def test_same_input_same_decision():
    s = situation(last_mocap_s=9.0, hold_since_s=9.7)
    assert supervise(s, LIM) == supervise(s, LIM)


def test_safe_target_clips_into_the_fence_and_refuses_non_finite():
    np.testing.assert_allclose(safe_target(np.array([1e9, -1e9, 1.0]), FENCE), [2.5, -2.5, 1.0])
    np.testing.assert_allclose(safe_target(np.array([0.1, 0.2, 0.3]), FENCE), [0.1, 0.2, 0.3])
    for bad in (math.nan, math.inf, -math.inf):
        assert safe_target(np.array([0.0, bad, 1.0]), FENCE) is None
    assert finite_frame(np.zeros(3), np.array([0, 0, 0, 1.0])) and not finite_frame(np.array([0, math.nan, 0]))


def test_the_shipped_touchdown_height_lies_between_resting_and_the_ground_effect_cushion():
    """Pushed down onto the pad from a hover 10 cm above it, the drone floats in ground effect at
    3-4.5 cm for a while, then rests: touchdown must mean resting (the simulator's contact), not floating."""
    from tornadodrone.env.world import World
    from tornadodrone.profiles import FlightConfig, load_profile, parse_profile, resolve_profile

    env = load_profile(resolve_profile("lmpl", "scenarios")).env
    env = env.model_copy(update={"realism": parse_profile({"env": {"realism": "ideal"}}).env.realism})  # no bounce
    world = World(env, n=1, cut_motors=False)
    world.reset(seeds=np.array([1], dtype=np.uint64))
    world.pos[0], world.vel[0] = world.pad.pos[0] + [0.0, 0.0, 0.1], world.pad.vel[0]
    heights = []
    for k in range(6 * env.policy_hz):
        world.status[0] = 0  # keep flying after contact, as the emulator does
        target = world.pad.pos.copy()
        target[0, 2] += 0.1 if k < 3 * env.policy_hz else -0.05
        world.step(target)
        heights.append(float(world.pos[0, 2] - world.pad.pos[0, 2]))
    pushed = np.array(heights[3 * env.policy_hz :])
    floating = pushed[(pushed > 0.03) & (np.arange(pushed.size) > 5)]  # after the first 5 steps of the push
    resting = pushed[-1]
    assert floating.size >= 5  # the cushion is there, for at least 5 policy steps
    shipped = [load_profile(resolve_profile(p, "flight")).flight.touchdown_height_m for p in ("dry-run", "vicon")]
    for height_m in (FlightConfig.model_fields["touchdown_height_m"].default, *shipped):
        assert resting + 0.005 < height_m < floating.min(), (height_m, resting, floating.min())
