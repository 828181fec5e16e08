"""The flight's safety supervisor: a pure function from what the flight knows to what it must do.

:func:`supervise` takes a :class:`Situation` (times, poses, attitude, signals; no sockets, no
clock reads) and :class:`Limits` and returns a :class:`Decision`: an :class:`Action`, the
:class:`~tornadodrone.errors.ExitCode` the flight ends with, and a one-line reason. The flight
loop calls it once per setpoint period and carries out the action; the few things the
supervisor remembers between calls (when a hold began, when the agent took over) are told to
it in the situation, so every row of the safety table (docs/flight.md) is a plain unit test.

Checks, first match wins (the rows that start before take-off live in the flight's preflight):

| condition | action | exit code |
|---|---|---|
| emergency stop (a second Ctrl-C / SIGTERM) | EMERGENCY_STOP | 9 |
| no log packet for ``link_silent_s`` | ABORT (stop setpoint, close link) | 5 |
| tilt beyond ``tilt_limit_deg`` (or a non-finite attitude) | CUT (stop the motors) | 8 |
| Ctrl-C / SIGTERM | LAND | 130 |
| a non-finite action or target | LAND | 1 |
| drone outside the geofence | LAND | 7 |
| mocap older than ``mocap_stale_s`` (a :func:`mocap_jump` is none) | HOLD; stale ``hold_before_land_s`` on: LAND | 6 |
| agent phase longer than ``max_flight_s`` | LAND | 1 |
| touchdown on the pad (agent phase) | CUT | 0 |

While landing only the first three rows apply.
"""

from __future__ import annotations

import math
from enum import Enum
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from tornadodrone.errors import ExitCode

if TYPE_CHECKING:  # for the annotation only: mocap.py brings the emulator with it
    from tornadodrone.link.mocap import MocapFrame


class Action(Enum):
    """What the flight loop does with the decision."""

    CONTINUE = "continue"  # fly on
    HOLD = "hold"  # re-send a setpoint at the drone's position, no new agent action
    LAND = "land"  # hand over to the high-level commander and land in place
    CUT = "cut"  # stop setpoint: motors off now (tilt; touchdown)
    EMERGENCY_STOP = "emergency stop"  # the supervisor's emergency stop: motors off, disarmed
    ABORT = "abort"  # the link is gone: best-effort stop setpoint, close the link


class Phase(Enum):
    """Where the flight is: the supervisor's checks differ per phase."""

    TAKEOFF = "takeoff"  # the high-level commander climbs to the start height
    AGENT = "agent"  # the agent streams position setpoints
    LANDING = "landing"  # the high-level commander lands


class Decision(NamedTuple):
    action: Action
    exit_code: ExitCode  # meaningful unless the action is CONTINUE or HOLD
    reason: str  # one line, for the flight log


CONTINUE = Decision(Action.CONTINUE, ExitCode.OK, "")


class Fence(NamedTuple):
    """The geofence: an axis-aligned box in the world frame."""

    min_m: np.ndarray  # (3,) [m, world] lower corner
    max_m: np.ndarray  # (3,) [m, world] upper corner

    def contains(self, pos_m: np.ndarray) -> bool:
        """Whether ``pos_m`` (3,) [m] is inside the box (a non-finite position is not)."""
        return bool(np.all(np.isfinite(pos_m)) and np.all(pos_m >= self.min_m) and np.all(pos_m <= self.max_m))

    def clip(self, pos_m: np.ndarray) -> np.ndarray:
        """``pos_m`` (3,) [m] moved to the nearest point inside the box."""
        return np.clip(pos_m, self.min_m, self.max_m)


class Limits(NamedTuple):
    """The limits :func:`supervise` enforces (from ``flight.safety`` and the arena)."""

    link_silent_s: float  # no log packet for this long: abort
    mocap_stale_s: float  # no mocap frame for this long: hold
    hold_before_land_s: float  # hold this long on stale mocap, then land
    tilt_limit_deg: float  # beyond this: cut
    max_flight_s: float  # agent phase longer than this: land
    fence: Fence
    pad_half_m: float  # half the pad's side [m]
    touchdown_height_m: float  # drone centre this close above the pad top: touchdown


class Situation(NamedTuple):
    """Everything the supervisor is told each period; times on the flight clock [s]."""

    now_s: float
    phase: Phase
    last_log_s: float  # last log packet from the Crazyflie (-inf: none yet)
    last_mocap_s: float  # last mocap frame received (-inf: none yet)
    drone_pos_m: np.ndarray | None  # (3,) [m, world] from the latest mocap frame; None: no frame yet
    pad_pos_m: np.ndarray | None  # (3,) [m, world] centre of the pad's top face
    rpy_rad: np.ndarray  # (3,) roll, pitch, yaw [rad] from the onboard estimator
    stop_signal: str | None = None  # "signal SIGINT" once one arrived
    emergency: bool = False  # emergency stop requested
    nonfinite: str | None = None  # what was not finite (an action, a target), if anything
    hold_since_s: float | None = None  # when the current hold began
    agent_since_s: float | None = None  # when the agent took over


def tilt_deg(roll_rad: float, pitch_rad: float) -> float:
    """Angle between body z and world z [deg] for a roll and pitch [rad] (NaN in: NaN out)."""
    c = math.cos(roll_rad) * math.cos(pitch_rad)
    return math.degrees(math.acos(max(-1.0, min(1.0, c)))) if math.isfinite(c) else math.nan


def on_pad(drone_pos_m: np.ndarray, pad_pos_m: np.ndarray, pad_half_m: float, touchdown_height_m: float) -> bool:
    """The drone's centre is within ``touchdown_height_m`` above the pad top, inside its footprint."""
    rel = drone_pos_m - pad_pos_m
    return bool(-0.05 < rel[2] < touchdown_height_m and abs(rel[0]) <= pad_half_m and abs(rel[1]) <= pad_half_m)


def _hard_limits(s: Situation, lim: Limits) -> Decision | None:
    """Rows that apply in every phase: emergency stop, silent link, tilt."""
    if s.emergency:
        return Decision(Action.EMERGENCY_STOP, ExitCode.EMERGENCY_STOP, "emergency stop")
    silent_s = s.now_s - s.last_log_s
    if silent_s > lim.link_silent_s:
        # Rounded up: a silence just past the limit (300.4 ms) must not read as the limit itself.
        return Decision(Action.ABORT, ExitCode.LINK_LOST, f"radio link silent for {math.ceil(1000 * silent_s)} ms")
    tilt = tilt_deg(float(s.rpy_rad[0]), float(s.rpy_rad[1]))
    if not tilt <= lim.tilt_limit_deg:  # NaN attitude: the estimate is lost, as bad as a tilt
        return Decision(Action.CUT, ExitCode.TILT, f"tilt {tilt:.0f} deg beyond {lim.tilt_limit_deg:.0f}")
    return None


def _mocap(s: Situation, lim: Limits) -> Decision | None:
    """Geofence and stale-mocap rows."""
    p = s.drone_pos_m
    if p is not None and not lim.fence.contains(p):
        return Decision(Action.LAND, ExitCode.GEOFENCE, f"geofence: drone at ({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f})")
    stale_s = s.now_s - s.last_mocap_s
    if stale_s > lim.mocap_stale_s:
        reason = f"mocap stale for {1000 * stale_s:.0f} ms"
        held_s = 0.0 if s.hold_since_s is None else s.now_s - s.hold_since_s
        action = Action.LAND if held_s > lim.hold_before_land_s else Action.HOLD
        return Decision(action, ExitCode.MOCAP_LOST, reason)
    return None


def _agent_phase(s: Situation, lim: Limits) -> Decision | None:
    """Time limit and touchdown, once the agent flies."""
    if s.phase is not Phase.AGENT or s.agent_since_s is None:
        return None
    if s.now_s - s.agent_since_s > lim.max_flight_s:
        return Decision(Action.LAND, ExitCode.FLIGHT_ENDED, f"no landing within {lim.max_flight_s:.0f} s")
    if s.drone_pos_m is not None and s.pad_pos_m is not None:
        if on_pad(s.drone_pos_m, s.pad_pos_m, lim.pad_half_m, lim.touchdown_height_m):
            return Decision(Action.CUT, ExitCode.OK, "touchdown on the pad")
    return None


def supervise(s: Situation, lim: Limits) -> Decision:
    """What the flight must do now (see the module's table); pure: same input, same decision."""
    hard = _hard_limits(s, lim)
    if hard is not None or s.phase is Phase.LANDING:
        return hard or CONTINUE
    if s.stop_signal:
        return Decision(Action.LAND, ExitCode.INTERRUPTED, s.stop_signal)
    if s.nonfinite:
        return Decision(Action.LAND, ExitCode.FLIGHT_ENDED, f"non-finite {s.nonfinite}")
    return _mocap(s, lim) or _agent_phase(s, lim) or CONTINUE


def safe_target(target_m: np.ndarray, fence: Fence) -> np.ndarray | None:
    """``target_m`` (3,) [m] clipped into the fence, or None when any component is not finite."""
    if not np.all(np.isfinite(target_m)):
        return None
    return fence.clip(np.asarray(target_m, float))


def finite_frame(*arrays: np.ndarray) -> bool:
    """Whether every array of a mocap frame is finite (a frame that is not is dropped)."""
    return all(bool(np.all(np.isfinite(a))) for a in arrays)


def bad_quaternion(quat_xyzw: np.ndarray) -> str | None:
    """Why a mocap attitude (4,) cannot be sent to the drone (its norm is not within 0.9-1.1), or None.

    A tracker that loses a body can report a zero quaternion; the drone's Kalman filter would fuse
    it as an attitude.
    """
    norm = float(np.linalg.norm(quat_xyzw))
    return None if 0.9 <= norm <= 1.1 else f"mocap: drone quaternion of norm {norm:.2f}"


# A body that moves faster than this between two mocap frames did not move: a marker swap, a
# reflection taken for a marker, another body's pose. A Crazyflie here flies at most ~1.1 m/s
# (the firmware's 1 m/s velocity cap and its 10 % overhead), the pads 1 m/s.
MOCAP_MAX_SPEED_MPS = 5.0
MOCAP_JUMP_SLACK_M = 0.05  # noise and a late frame's worth of motion


def mocap_jump(last: MocapFrame, new: MocapFrame, horizon_s: float) -> str | None:
    """Why mocap frame ``new`` cannot follow ``last``, the last one accepted, or None if it can.

    A body jumps when it moved more than ``MOCAP_MAX_SPEED_MPS`` times the time since the last
    accepted frame, that time capped at ``horizon_s`` (the stale-mocap limit), plus
    ``MOCAP_JUMP_SLACK_M``. The cap makes a jump that persists stay a jump: its frames are
    dropped, the mocap goes stale, and the stale rule holds and then lands.

    Args:
        last, new: frames (their time [s], drone and pad positions (3,) [m] are read).
        horizon_s: the longest gap [s] over which motion is allowed for.
    """
    gap_s = max(0.0, new.t_s - last.t_s)
    allowed_m = MOCAP_MAX_SPEED_MPS * min(gap_s, horizon_s) + MOCAP_JUMP_SLACK_M
    for body, before, now in (("drone", last.drone_pos, new.drone_pos), ("pad", last.pad_pos, new.pad_pos)):
        moved_m = float(np.linalg.norm(np.asarray(now) - before))
        if moved_m > allowed_m:
            return f"{body} moved {moved_m:.2f} m in {1000 * gap_s:.0f} ms"
    return None
