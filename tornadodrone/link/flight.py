"""Fly the agent on a Crazyflie: check, connect, arm, take off, land on the pad.

The flight loop runs at ``setpoint_hz`` (>= 100 Hz) on an injected :class:`Clock`: each period
it feeds the latest mocap frame to the onboard estimator, asks the :mod:`supervisor` what to do,
and, at the policy's trained rate, asks the agent (:mod:`pilot`) for a new position target,
which the supervisor's :func:`~tornadodrone.link.supervisor.safe_target` checks (finite, inside
the fence) before it is sent. Everything cflib lives behind :class:`~.crazyflie_link.Link`;
the dry-run rig (emulator, sim mocap, VRPN feeder) in :mod:`dryrun`; the log writer in
:mod:`flight_log`.

Before connecting (exit 2 unless noted, nothing started): the output folder is created and
test-written; the URI is parsed (an unknown ``udp://`` host: exit 3); the fence must be a box
whose ceiling is above the take-off height; the actor's metadata must fly (policy rate, action
scale, profile). Before arming: the battery (exit 4) and the first mocap frame, which must be
inside the fence (exit 7). Every flight writes its run folder on every exit path once the
output folder is known to be writable.
"""

from __future__ import annotations

import contextlib
import math
import signal
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tornadodrone.env.estimation import PadVelocityEstimator
from tornadodrone.errors import INTERRUPT_SIGNALS, BadInputError, ExitCode, TornadoError
from tornadodrone.link import supervisor as sv
from tornadodrone.link.clock import Clock, MonotonicClock
from tornadodrone.link.crazyflie_link import CrazyflieLink, Link, check_uri
from tornadodrone.link.errors import FlightError
from tornadodrone.link.flight_log import FlightLog, check_writable, write_flight_run
from tornadodrone.link.mocap import MocapError, MocapFrame, MocapSource, MotionCaptureSource
from tornadodrone.link.pilot import FlightPilot
from tornadodrone.link.supervisor import Action, Phase
from tornadodrone.policy.agent import Agent
from tornadodrone.profiles import FlightConfig, Profile

if TYPE_CHECKING:
    from tornadodrone.link.dryrun import DryRun

PAD_VELOCITY_TAU_S = 0.05  # the pad-velocity low-pass of the flight (and of realism.pad_velocity_tau_s)

__all__ = ["Flight", "FlightError", "FlightLog", "check_flight", "fly", "fly_profile", "preflight_checks"]

BATTERY_WAIT_S = 2.0  # the battery block comes every 100 ms; no reading in this long: link broken
POLL_S = 0.01  # waiting loops (battery, first frame, landing) check this often
TAKEOFF_SETTLE_S = 0.5  # after the take-off duration, before the agent takes over


def _xyz(a: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.2f}" for v in a) + ")"


def fence_of(cfg: FlightConfig) -> sv.Fence:
    """The arena box of ``cfg`` as a :class:`Fence`; refuses an inverted box or a low ceiling.

    Raises:
        BadInputError: ``arena_min_m`` not below ``arena_max_m`` on every axis, or the take-off
            height outside the box's z range (exit 2).
    """
    lo, hi = np.array(cfg.arena_min_m, float), np.array(cfg.arena_max_m, float)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo < hi)):
        raise BadInputError(f"flight.arena_min_m {_xyz(lo)} must be below flight.arena_max_m {_xyz(hi)} on every axis")
    if not lo[2] < cfg.start_height_m < hi[2]:
        raise BadInputError(f"flight.start_height_m {cfg.start_height_m} is outside the fence's z range "
                            f"({lo[2]}, {hi[2]}) m")  # fmt: skip
    return sv.Fence(lo, hi)


def preflight_checks(cfg: FlightConfig, agent: Agent, resolve_host: bool = True) -> FlightPilot:
    """Everything checked before anything starts: URI (and its host, with ``resolve_host``), fence,
    what the agent flies with."""
    check_uri(cfg.uri, resolve=resolve_host)
    fence_of(cfg)
    return FlightPilot(agent)


def limits_of(cfg: FlightConfig, pad_size_m: float) -> sv.Limits:
    s = cfg.safety
    return sv.Limits(s.link_silent_s, s.mocap_stale_s, s.hold_before_land_s, s.tilt_limit_deg, s.max_flight_s,
                  fence_of(cfg), pad_size_m / 2, cfg.touchdown_height_m)  # fmt: skip


class Flight:
    """One flight of ``pilot`` over ``link`` with poses from ``mocap``, timed by ``clock``."""

    def __init__(self, cfg: FlightConfig, pilot: FlightPilot, link: Link, mocap: MocapSource | None,
                 clock: Clock, log: FlightLog) -> None:  # fmt: skip
        self.cfg, self.pilot, self.link, self.mocap, self.clock, self.log = cfg, pilot, link, mocap, clock, log
        self.limits = limits_of(cfg, pilot.pad_size_m)
        self.frame: MocapFrame | None = None
        self.last_frame_s = -math.inf
        self.pad_vel_mps = np.zeros(3)  # (3,) [m/s, world] low-pass filtered from pad poses
        # The same estimator the simulated observation uses (realism.pad_velocity: mocap), 50 ms low-pass.
        self.pad_vel_estimator = PadVelocityEstimator(1, tau_s=PAD_VELOCITY_TAU_S)
        self.stop_requested: str | None = None  # set by the signal handler
        self.nonfinite: str | None = None  # what the agent produced that was not finite
        self.frames_dropped = 0  # mocap frames dropped in a row (sv.mocap_jump, sv.bad_quaternion)
        self._estop = threading.Event()
        self.t0 = clock.now()

    def now(self) -> float:
        """Flight time [s] since this flight began."""
        return self.clock.now() - self.t0

    def emergency_stop(self) -> None:
        """Cut the motors at the next period (thread-safe)."""
        self._estop.set()

    # ------------------------------------------------------------------ inputs
    def _poll_mocap(self) -> None:
        frame = self.mocap.read()
        if frame is None or not sv.finite_frame(frame.drone_pos, frame.drone_quat, frame.pad_pos):
            return  # a non-finite frame is a missing one: the stale-mocap rule handles a run of them
        # A jump or a broken attitude is a missing frame too, said once per run of them.
        bad = sv.bad_quaternion(frame.drone_quat)
        if bad is None and self.frame is not None:
            jump = sv.mocap_jump(self.frame, frame, self.limits.mocap_stale_s)
            bad = None if jump is None else f"mocap jump: {jump}"
        if bad is not None:
            if not self.frames_dropped:
                self.log.event(self.now(), f"{bad}; frames dropped until they are whole and agree again")
            self.frames_dropped += 1
            return
        if self.frames_dropped:
            self.log.event(self.now(), f"mocap: {self.frames_dropped} frames dropped")
            self.frames_dropped = 0
        self.pad_vel_mps = self.pad_vel_estimator.update(frame.pad_pos, frame.t_s)[0]
        self.frame, self.last_frame_s = frame, self.clock.now()
        self.link.send_extpose(frame.drone_pos, frame.drone_quat)

    def _situation(self, phase: Phase, hold_since_s: float | None = None,
                   agent_since_s: float | None = None) -> sv.Situation:  # fmt: skip
        f = self.frame
        return sv.Situation(
            now_s=self.clock.now(), phase=phase, last_log_s=self.link.state.last_log_s,
            last_mocap_s=self.last_frame_s, drone_pos_m=None if f is None else f.drone_pos,
            pad_pos_m=None if f is None else f.pad_pos, rpy_rad=self.link.state.rpy_rad,
            stop_signal=self.stop_requested, emergency=self._estop.is_set(), nonfinite=self.nonfinite,
            hold_since_s=hold_since_s, agent_since_s=agent_since_s,
        )  # fmt: skip

    def _wait(self, ready: Callable[[], bool], timeout_s: float) -> bool:
        deadline = self.clock.now() + timeout_s
        while not ready() and self.clock.now() < deadline:
            self.clock.sleep_until(self.clock.now() + POLL_S)
        return ready()

    # ------------------------------------------------------------------ before take-off
    def preflight(self) -> None:
        """Battery, then the first mocap frame inside the fence, then arm (nothing armed on failure)."""
        s, uri = self.cfg.safety, self.cfg.uri
        if not self._wait(lambda: self.link.state.vbat_v is not None, BATTERY_WAIT_S):
            raise FlightError(f"{uri}: no battery reading (pm.vbat) within {BATTERY_WAIT_S:.0f} s",
                              ExitCode.LINK_LOST)  # fmt: skip
        vbat = self.link.state.vbat_v
        if vbat < s.battery_critical_v:
            raise FlightError(f"{uri}: battery {vbat:.2f} V below {s.battery_critical_v:.2f} V", ExitCode.BATTERY)
        if vbat < s.battery_warn_v:
            self.log.event(self.now(), f"battery low warning {vbat:.2f} V")
        if not self._wait(self._first_frame, self.cfg.mocap.connect_timeout_s):
            raise FlightError(f"mocap: no frame within {self.cfg.mocap.connect_timeout_s:.1f} s", ExitCode.MOCAP_LOST)
        p, fence = self.frame.drone_pos, self.limits.fence
        if not fence.contains(p):
            raise FlightError(f"geofence: the drone starts at {_xyz(p)} m, outside {_xyz(fence.min_m)}.."
                              f"{_xyz(fence.max_m)} m; not armed", ExitCode.GEOFENCE)  # fmt: skip
        if self.stop_requested:
            raise FlightError(f"{self.stop_requested} before take-off; not armed", ExitCode.INTERRUPTED)
        self.link.arm()
        self.log.event(self.now(), "armed")

    def _first_frame(self) -> bool:
        self._poll_mocap()
        return self.frame is not None

    # ------------------------------------------------------------------ the loop
    def _tick(self, period_s: float, next_t: float) -> float:
        next_t += period_s
        if next_t > self.clock.now():
            self.clock.sleep_until(next_t)
            return next_t
        return self.clock.now()  # late: do not try to catch up

    def _send(self, target_m: np.ndarray) -> None:
        self.link.send_position(target_m)
        self.log.setpoint_times.append(self.clock.now())

    def run(self) -> ExitCode:
        """Take off, fly the agent to touchdown or a limit; return the exit code (the log says why)."""
        cfg, period = self.cfg, 1.0 / self.cfg.setpoint_hz
        self.link.takeoff(cfg.start_height_m, cfg.takeoff_s)
        self.log.event(self.now(), "takeoff")
        start = self.clock.now()
        takeoff_end, next_t, last = start + cfg.takeoff_s + TAKEOFF_SETTLE_S, start, start
        phase, target, hold_since, agent_since, next_policy = Phase.TAKEOFF, None, None, None, -math.inf
        while True:
            now = self.clock.now()
            self.log.loop_periods.append(now - last)
            last = now
            self._poll_mocap()
            d = sv.supervise(self._situation(phase, hold_since, agent_since), self.limits)
            if d.action is Action.HOLD:
                if hold_since is None:
                    hold_since = now
                    self.log.event(self.now(), f"hold: {d.reason}")
                if target is not None:
                    self._hold()
            elif d.action is not Action.CONTINUE:
                return self._execute(d)
            else:
                hold_since = None
                if phase is Phase.TAKEOFF and now >= takeoff_end and self.frame is not None:
                    phase, agent_since = Phase.AGENT, now
                    self.log.event(self.now(), "agent takes over")  # the ready line: airborne, handlers set
                if phase is Phase.AGENT:
                    target, next_policy = self._agent_step(now, target, next_policy)
            next_t = self._tick(period, next_t)

    def _hold(self) -> None:
        pos = self.link.state.pos_m if self.frame is None else self.frame.drone_pos
        held = sv.safe_target(pos, self.limits.fence)
        if held is not None:
            self._send(held)

    def _agent_step(self, now: float, target: np.ndarray | None, next_policy: float) -> tuple[np.ndarray | None, float]:
        """Re-send the target; at the policy rate, a new one from the agent (checked first)."""
        if now >= next_policy:
            next_policy = now + 1.0 / self.pilot.policy_hz
            f = self.frame
            checked = sv.safe_target(self.pilot.target(f.drone_pos, self._raw_observation()), self.limits.fence)
            if checked is None:
                self.nonfinite = "target from the agent (NaN or inf)"  # the supervisor lands next period
                return target, next_policy
            target = checked
            self._send(target)
            self.log.mocap_latency_s.append(self.clock.now() - f.t_s)
        elif target is not None:
            self._send(target)
        self._record(target)
        return target, next_policy

    def _raw_observation(self) -> np.ndarray:
        """The observation's components (15,) in SI units (env.observation.OBS_LAYOUT); the agent normalises."""
        f, st = self.frame, self.link.state
        return np.concatenate([st.rpy_rad, st.vel_mps, st.gyro_radps, f.pad_pos - f.drone_pos,
                               self.pad_vel_mps - st.vel_mps])  # fmt: skip

    def _record(self, target: np.ndarray | None) -> None:
        f = self.frame
        if f is None or target is None:
            return
        st = self.link.state
        self.log.steps.append({"t_s": self.now(), "drone_pos": f.drone_pos, "drone_vel": st.vel_mps,
                               "pad_pos": f.pad_pos, "pad_vel": self.pad_vel_mps.copy(), "target": target,
                               "drone_quat": f.drone_quat, "est_pos": st.pos_m, "gyro": st.gyro_radps,
                               "acc_g": st.acc_g, "motor_pwm": st.motor_pwm,
                               "vbat_v": math.nan if st.vbat_v is None else st.vbat_v})  # fmt: skip

    # ------------------------------------------------------------------ endings
    def _execute(self, d: sv.Decision) -> ExitCode:
        if d.action is Action.LAND:
            return self._land(d.exit_code, d.reason)
        if d.action is Action.ABORT:
            return self._abort(d.reason)
        if d.action is Action.EMERGENCY_STOP:
            return self._cut(d.exit_code, d.reason, emergency=True)
        if d.exit_code is ExitCode.OK:
            self._record_touchdown()
        return self._cut(d.exit_code, d.reason)

    def _record_touchdown(self) -> None:
        f, st = self.frame, self.link.state
        rel, rv = f.drone_pos - f.pad_pos, st.vel_mps - self.pad_vel_mps
        tilt = sv.tilt_deg(float(st.rpy_rad[0]), float(st.rpy_rad[1]))
        self.log.touchdown = {"offset_cm": 100 * float(np.hypot(rel[0], rel[1])),
                              "speed_mps": float(np.linalg.norm(rv)), "vz_mps": float(rv[2]), "tilt_deg": tilt,
                              "time_s": self.now()}  # fmt: skip

    def _cut(self, code: ExitCode, reason: str, emergency: bool = False) -> ExitCode:
        if emergency:
            self.link.emergency_stop()
        else:
            self.link.stop_motors()
        self.log.event(self.now(), f"motors stopped: {reason}")
        return self.log.end("success" if code is ExitCode.OK else "crash", reason, code)

    def _abort(self, reason: str) -> ExitCode:
        with contextlib.suppress(Exception):  # best effort: the link is already gone; the firmware cuts at 2 s
            self.link.stop_motors()
        self.log.event(self.now(), f"abort: {reason}")
        return self.log.end("crash", reason, ExitCode.LINK_LOST)

    def _landed(self) -> bool:
        if self.link.state.pos_m[2] < 0.03:
            return True
        f = self.frame
        lim = self.limits
        return f is not None and sv.on_pad(f.drone_pos, f.pad_pos, lim.pad_half_m, lim.touchdown_height_m)

    def _land(self, code: ExitCode, reason: str) -> ExitCode:
        """Hand over to the high-level commander and land where the drone is (or on the pad if under it)."""
        self.log.event(self.now(), f"land: {reason}")
        self.link.notify_setpoint_stop()
        self.link.land(0.0, self.cfg.land_s)
        deadline = self.clock.now() + self.cfg.land_s + 2.0
        while self.clock.now() < deadline:
            self._poll_mocap()
            d = sv.supervise(self._situation(Phase.LANDING), self.limits)
            if d.action in (Action.EMERGENCY_STOP, Action.CUT):
                return self._cut(d.exit_code, d.reason, emergency=d.action is Action.EMERGENCY_STOP)
            if d.action is Action.ABORT or self._landed():
                break
            self.clock.sleep_until(self.clock.now() + POLL_S)
        self.link.hl_stop()
        self.log.event(self.now(), "landed, motors off")
        return self.log.end("timeout", reason, code)


LANDING_SIGNALS = (*INTERRUPT_SIGNALS, *((signal.SIGTSTP,) if hasattr(signal, "SIGTSTP") else ()))


@contextlib.contextmanager
def _signals_land(flight: Flight) -> Iterator[None]:
    """Ctrl-C, SIGTERM, a hang-up (the terminal or ssh session gone) or Ctrl-Z: land; a second one:
    emergency stop. Ctrl-Z lands rather than suspends: a stopped process stops the setpoints, and the
    firmware then cuts the motors in the air. Main thread only (Python's rule)."""

    def on_signal(signum, _frame) -> None:
        if flight.stop_requested:  # the second one: no more landing, cut the motors
            flight.emergency_stop()
        flight.stop_requested = f"signal {signal.Signals(signum).name}"

    handlers = {}
    if threading.current_thread() is threading.main_thread():
        for sig in LANDING_SIGNALS:
            handlers[sig] = signal.signal(sig, on_signal)
    try:
        yield
    finally:
        for sig, h in handlers.items():
            signal.signal(sig, h)


def fly(cfg: FlightConfig, pilot: FlightPilot, link: Link, make_mocap: Callable[[], MocapSource],
        log: FlightLog, clock: Clock) -> ExitCode:  # fmt: skip
    """Connect, check, fly and land over ``link``; closes link and mocap on every path.

    Raises:
        FlightError: the flight could not start (the log records why).
    """
    flight = Flight(cfg, pilot, link, None, clock, log)
    with _signals_land(flight):
        try:
            try:
                flight.mocap = make_mocap()
            except MocapError as exc:
                raise FlightError(str(exc), ExitCode.MOCAP_LOST) from None
            link.connect(cfg.safety.connect_timeout_s)
            flight.preflight()
            try:
                return flight.run()
            except Exception as exc:  # ours, not the drone's: land before it propagates (closing the link cuts)
                with contextlib.suppress(Exception):
                    flight._land(ExitCode.FLIGHT_ENDED, f"internal error ({type(exc).__name__}: {exc})")
                raise
        finally:
            try:
                link.close()
            finally:
                if flight.mocap is not None:
                    flight.mocap.close()


def _real_mocap(cfg: FlightConfig) -> Callable[[], MocapSource]:
    m = cfg.mocap
    return lambda: MotionCaptureSource(m.type, m.host, m.drone_body, m.pad_body, m.connect_timeout_s)


def check_flight(profile: Profile, agent: Agent, out_dir: Path) -> tuple[FlightPilot, DryRun | None]:
    """Every check of the flight's input, before anything starts: the URI's form, fence, the agent, a
    dry run's scenario, then the run folder (created, nothing written in it). Looking the link's
    host up is the flight's first step (:func:`fly_profile`): a host that does not resolve is a
    flight that could not start, and its run folder says so.

    Raises:
        BadInputError: bad input (exit 2).
    """
    from tornadodrone.link.dryrun import DryRun

    pilot = preflight_checks(profile.flight, agent, resolve_host=False)
    dry = DryRun(profile.flight) if profile.flight.emulator is not None else None  # resolves the scenario
    check_writable(out_dir)
    return pilot, dry


def fly_profile(profile: Profile, agent: Agent, out_dir: Path, clock: Clock | None = None,
                on_event: Callable[[float, str], None] | None = None,
                on_checked: Callable[[], None] | None = None) -> FlightLog:  # fmt: skip
    """Fly ``profile.flight`` (with an ``emulator`` block: a dry run); write the run folder to ``out_dir``.

    Args:
        on_event: told ``(t_s, what)`` of every flight event as it happens; ``agent takes over``
            means airborne with the signal handlers installed.
        on_checked: called once :func:`check_flight` has passed, before anything starts.

    Raises:
        TornadoError: a check failed or the flight could not start; its ``exit_code`` says why
            (:func:`check_flight`'s BadInputError: before anything started, no run folder
            written; FlightError: 3-7, the run folder written).
    """
    cfg, clock = profile.flight, clock or MonotonicClock()
    pilot, dry = check_flight(profile, agent, out_dir)
    if on_checked is not None:
        on_checked()
    log = FlightLog(on_event=on_event)
    t0 = clock.now()
    try:
        check_uri(cfg.uri)  # the host lookup: exit 3, logged
        with contextlib.ExitStack() as stack:
            make_mocap = dry.start(stack) if dry is not None else _real_mocap(cfg)
            fly(cfg, pilot, CrazyflieLink(cfg.uri, clock, cfg.controller), make_mocap, log, clock)
    except TornadoError as exc:
        log.event(clock.now() - t0, str(exc))
        log.end("crash", str(exc), exc.exit_code)
        raise
    except KeyboardInterrupt:  # a signal before the flight's own handlers (which land) were installed
        log.event(clock.now() - t0, "interrupted before take-off")
        log.end("timeout", "interrupted before take-off", ExitCode.INTERRUPTED)
        raise
    finally:
        realism = f"emulated ({dry.env.realism.name})" if dry is not None else "real flight"
        try:
            write_flight_run(log, out_dir, profile, agent.describe(), realism)
        except OSError as exc:  # a full disk: say what the flight did, since its log cannot
            flown = f"the flight ended {log.outcome} ({log.reason or 'no reason'}, exit {int(log.exit_code)})"
            raise OSError(exc.errno, f"{exc.strerror or exc}; {flown}, its log is incomplete", exc.filename) from None
    return log
