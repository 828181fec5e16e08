"""The flight loop on a fake clock with a fake Crazyflie and fake mocap: no sockets, no sleeps."""

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import V1_POLICY

from tornadodrone.errors import ExitCode
from tornadodrone.link.clock import FakeClock
from tornadodrone.link.crazyflie_link import LinkState
from tornadodrone.link.flight import FlightError, fly
from tornadodrone.link.flight_log import FlightLog
from tornadodrone.link.mocap import MocapFrame
from tornadodrone.link.pilot import FlightPilot
from tornadodrone.policy import Agent
from tornadodrone.profiles import load_profile

ROOT = Path(__file__).resolve().parents[1]


class FakeLink:
    """Records every call; its log packets arrive whenever the flight sends something."""

    def __init__(self, clock: FakeClock, vbat_v: float = 4.1) -> None:
        self.clock, self.calls = clock, []
        self.state = LinkState(vbat_v=vbat_v, last_log_s=clock.now())

    def _call(self, name, *args):
        self.calls.append((name, *args))
        self.state.last_log_s = self.clock.now()

    def connect(self, timeout_s):
        self._call("connect")

    def arm(self):
        self._call("arm")

    def takeoff(self, height_m, duration_s):
        self._call("takeoff", height_m)
        self.state.pos_m = np.array([0.0, 0.0, height_m])

    def land(self, height_m, duration_s):
        self._call("land")
        self.state.pos_m = np.array([0.0, 0.0, 0.0])  # landed at once

    def hl_stop(self):
        self._call("hl_stop")

    def send_extpose(self, pos_m, quat_xyzw):
        self._call("extpose", np.array(pos_m), np.array(quat_xyzw))

    def send_position(self, target_m, yaw_rad=0.0):
        self._call("position", np.array(target_m, float))

    def notify_setpoint_stop(self):
        self._call("notify_stop")

    def stop_motors(self):
        self._call("stop")

    def emergency_stop(self):
        self._call("emergency_stop")

    def close(self):
        self._call("close")

    def names(self):
        return [c[0] for c in self.calls]

    def setpoints(self):
        return np.array([c[1] for c in self.calls if c[0] == "position"]).reshape(-1, 3)


class FakeMocap:
    """A drone hovering at ``drone_m`` and a pad far below it, one frame per read."""

    def __init__(self, clock: FakeClock, drone_m=(0.0, 0.0, 1.2)) -> None:
        self.clock, self.drone_m = clock, np.array(drone_m, float)

    def read(self):
        quat = np.array([0.0, 0.0, 0.0, 1.0])
        return MocapFrame(self.clock.now(), self.drone_m.copy(), quat, np.array([-2.0, -2.0, 0.5]), quat)

    def close(self):
        pass


class StubActor:
    """An actor with the bundled agent's metadata whose every action is ``value``."""

    def __init__(self, meta: dict, value: float) -> None:
        self.meta, self.value = meta, value

    def act(self, obs):
        return np.full(3, self.value, np.float32)


def stub_agent(value: float) -> Agent:
    agent = Agent.load(V1_POLICY)  # offset mode, 0.25 m: the numbers below
    agent.actor = StubActor(agent.actor.meta, value)
    return agent


def run(value: float, drone_m=(0.0, 0.0, 1.2), vbat_v=4.1, max_flight_s=40.0, mocap_of=None, link_cls=None):
    """Fly the stub agent; ``mocap_of(clock)`` and ``link_cls`` replace FakeMocap and FakeLink."""
    cfg = load_profile(ROOT / "profiles" / "flight" / "dry-run.yaml").flight
    cfg = cfg.model_copy(update={"safety": cfg.safety.model_copy(update={"max_flight_s": max_flight_s})})
    clock = FakeClock(100.0)
    link, log = (link_cls or FakeLink)(clock, vbat_v), FlightLog()
    mocap = (lambda: mocap_of(clock)) if mocap_of else (lambda: FakeMocap(clock, drone_m))
    code = fly(cfg, FlightPilot(stub_agent(value)), link, mocap, log, clock)
    return code, link, log


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_action_lands_and_sends_nothing_non_finite(value):
    code, link, log = run(value)
    assert code is ExitCode.FLIGHT_ENDED and "non-finite" in log.reason
    assert "land" in link.names() and link.names()[-2:] == ["hl_stop", "close"]
    sent = link.setpoints()
    assert len(sent) == 0 or np.all(np.isfinite(sent))
    assert all(np.all(np.isfinite(c[1])) for c in link.calls if c[0] == "extpose")


def test_absurd_action_is_clipped_into_the_fence():
    code, link, log = run(1e9, drone_m=(2.45, 0.0, 1.2), max_flight_s=1.0)
    sent = link.setpoints()
    assert code is ExitCode.FLIGHT_ENDED and len(sent) > 50  # flew its second at 100 Hz, then landed
    assert np.all(sent <= [2.5, 2.5, 2.5]) and np.all(sent >= [-2.5, -2.5, -0.1])
    np.testing.assert_allclose(sent[0], [2.5, 0.25, 1.45])  # one action_scale_m step, x clipped to the fence


def test_start_outside_the_fence_is_refused_before_arming():
    with pytest.raises(FlightError) as exc:
        run(0.0, drone_m=(3.0, 0.0, 0.02))
    assert exc.value.exit_code is ExitCode.GEOFENCE and "not armed" in str(exc.value)


def test_low_battery_is_refused_before_arming():
    with pytest.raises(FlightError) as exc:
        run(0.0, vbat_v=3.5)
    assert exc.value.exit_code is ExitCode.BATTERY


def test_loop_runs_at_the_setpoint_rate_on_the_fake_clock():
    code, link, log = run(0.0, max_flight_s=2.0)
    assert code is ExitCode.FLIGHT_ENDED and log.reason == "no landing within 2 s"
    assert log.setpoint_rate_hz() == pytest.approx(100.0, rel=1e-6)
    assert "arm" in link.names() and link.names().index("arm") < link.names().index("takeoff")


class JumpingMocap(FakeMocap):
    """FakeMocap whose drone appears ``jump_m`` m aside from ``from_s`` on, for ``frames`` frames (None: for good)."""

    def __init__(self, clock, from_s: float, jump_m: float = 1.0, frames: int | None = None) -> None:
        super().__init__(clock)
        self.from_s, self.jump_m, self.frames = clock.now() + from_s, jump_m, frames

    def read(self):
        frame = super().read()
        if self.clock.now() >= self.from_s and (self.frames is None or self.frames > 0):
            self.frames = None if self.frames is None else self.frames - 1
            return frame._replace(drone_pos=frame.drone_pos + [self.jump_m, 0.0, 0.0])
        return frame


class StreamingLink(FakeLink):
    """A FakeLink whose log packets keep arriving whether or not the flight sends anything (a live radio)."""

    @property
    def state(self):
        self._state.last_log_s = self.clock.now()
        return self._state

    @state.setter
    def state(self, value):
        self._state = value


def _fly_with(mocap_of):
    return run(0.0, max_flight_s=2.0, mocap_of=mocap_of, link_cls=StreamingLink)


def test_a_mocap_jump_that_persists_is_dropped_held_on_and_landed_on_without_ever_being_sent():
    code, link, log = _fly_with(lambda clock: JumpingMocap(clock, from_s=1.0))
    events = [what for _, what in log.events]
    assert code is ExitCode.MOCAP_LOST and "mocap" in log.reason and "land" in link.names()
    assert any(e.startswith("mocap jump: drone moved 1.00 m in") for e in events)
    poses = np.array([c[1] for c in link.calls if c[0] == "extpose"])
    assert np.all(np.abs(poses[:, 0]) < 0.01)  # the drone was never told it stood 1 m off


def test_a_single_jumping_frame_is_dropped_and_the_flight_goes_on():
    code, link, log = _fly_with(lambda clock: JumpingMocap(clock, from_s=1.0, frames=1))
    events = [what for _, what in log.events]
    assert code is ExitCode.FLIGHT_ENDED and log.reason == "no landing within 2 s"  # not a mocap loss
    assert "mocap: 1 frames dropped" in events


def test_mocap_jump_allows_fast_real_motion_and_a_gap_but_not_a_teleport():
    from tornadodrone.link import supervisor as sv

    quat = np.array([0.0, 0.0, 0.0, 1.0])

    def frame(t_s, drone=(0.0, 0.0, 0.0), pad=(0.0, 0.0, 0.0)):
        return MocapFrame(t_s, np.array(drone), quat, np.array(pad), quat)

    last = frame(0.0)
    assert sv.mocap_jump(last, frame(0.01, drone=(0.02, 0, 0)), 0.1) is None  # 2 m/s for 10 ms
    assert sv.mocap_jump(last, frame(0.1, drone=(0.5, 0, 0)), 0.1) is None  # after a 0.1 s gap
    assert "drone moved 0.30 m" in sv.mocap_jump(last, frame(0.01, drone=(0.3, 0, 0)), 0.1)
    assert "drone moved 1.00 m" in sv.mocap_jump(last, frame(5.0, drone=(1.0, 0, 0)), 0.1)  # gap capped
    assert "pad moved" in sv.mocap_jump(last, frame(0.01, pad=(0, 0.4, 0)), 0.1)


class ZeroQuaternionMocap(FakeMocap):
    """FakeMocap whose drone attitude reads (0, 0, 0, 0) from ``from_s`` on: the tracker lost the body."""

    def __init__(self, clock, from_s: float) -> None:
        super().__init__(clock)
        self.from_s = clock.now() + from_s

    def read(self):
        frame = super().read()
        return frame._replace(drone_quat=np.zeros(4)) if self.clock.now() >= self.from_s else frame


def test_a_zero_quaternion_is_never_sent_and_a_run_of_them_lands_the_drone():
    code, link, log = _fly_with(lambda clock: ZeroQuaternionMocap(clock, from_s=1.0))
    assert code is ExitCode.MOCAP_LOST and "land" in link.names()
    assert any(what.startswith("mocap: drone quaternion of norm 0.00") for _, what in log.events)
    assert all(abs(np.linalg.norm(c[2]) - 1) < 1e-9 for c in link.calls if c[0] == "extpose")
