"""What a flight records, and the one place in ``link/`` that writes it as a run folder.

:class:`FlightLog` collects steps and events during the flight; :func:`write_flight_run` writes
it through :mod:`tornadodrone.runfolder` (``run.json`` + ``flight/``: ``profile.yaml``,
``traces.npz``, ``episodes.csv``, ``summary.json``), which ``tornado report`` reads, and
``flight/flight_log.csv``: the flight in the NanoBench column layout, which ``tornado calibrate``
reads. :func:`check_writable` runs before connecting, so an unwritable folder is found before
anything flies.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from tornadodrone import runfolder
from tornadodrone.calibration.flightlog import log_frame
from tornadodrone.errors import BadInputError, ExitCode, writing
from tornadodrone.evaluation import metrics
from tornadodrone.outdir import is_run_entry, lock_folder
from tornadodrone.profiles import Profile


@dataclass
class FlightLog:
    """What a flight records; times are flight time [s] (0 = the flight started)."""

    steps: list[dict] = field(default_factory=list)  # one per agent-phase loop iteration
    events: list[tuple[float, str]] = field(default_factory=list)  # (t_s, what happened)
    setpoint_times: list[float] = field(default_factory=list)  # clock time of each position setpoint [s]
    mocap_latency_s: list[float] = field(default_factory=list)  # frame arrival -> the setpoint computed from it
    loop_periods: list[float] = field(default_factory=list)  # [s]
    outcome: str = "timeout"
    reason: str = ""
    exit_code: ExitCode = ExitCode.FLIGHT_ENDED
    touchdown: dict = field(default_factory=dict)
    on_event: Callable[[float, str], None] | None = None  # told of every event as it happens

    def event(self, t_s: float, what: str) -> None:
        """Record an event and tell ``on_event``; an ``on_event`` that fails (a closed or full stdout) is
        dropped, never raised: in the air, an exception out of the loop would stop the setpoints."""
        self.events.append((round(t_s, 4), what))
        if self.on_event is not None:
            try:
                self.on_event(t_s, what)
            except Exception:  # noqa: BLE001 - the log keeps the event; only its echo is lost
                self.on_event = None

    def end(self, outcome: str, reason: str, exit_code: ExitCode) -> ExitCode:
        """Record how the flight ended; returns ``exit_code``."""
        self.outcome, self.reason, self.exit_code = outcome, reason, ExitCode(exit_code)
        return self.exit_code

    def setpoint_rate_hz(self) -> float:
        if len(self.setpoint_times) < 2:
            return 0.0
        return (len(self.setpoint_times) - 1) / (self.setpoint_times[-1] - self.setpoint_times[0])

    def latency_ms(self) -> dict[str, float]:
        if not self.mocap_latency_s:
            return {"median": math.nan, "p99": math.nan}
        lat = 1000 * np.array(self.mocap_latency_s)
        return {"median": float(np.median(lat)), "p99": float(np.percentile(lat, 99))}

    def jitter_ms(self) -> dict[str, float]:
        if len(self.loop_periods) < 2:
            return {"median": math.nan, "p99": math.nan}
        dev = np.abs(np.array(self.loop_periods) - statistics.median(self.loop_periods)) * 1000
        return {"median": float(np.median(dev)), "p99": float(np.percentile(dev, 99))}


FLIGHT_ENTRIES = ("flight", "run.json")  # what write_flight_run writes into the folder


def check_writable(folder: Path) -> None:
    """Create ``folder`` and write a file in it, before anything connects.

    Raises:
        BadInputError: the folder cannot be created or written (exit 2), naming it.
    """
    probe = folder / ".write-test"
    if folder.exists() and not folder.is_dir():
        raise BadInputError(f"--out {folder}: exists and is not a folder")
    try:
        if folder.is_dir() and any(is_run_entry(e) for e in folder.iterdir()):  # never overwrite another run
            raise BadInputError(f"--out {folder}: already holds a run folder (choose another --out)")
        for name in FLIGHT_ENTRIES:  # found after the landing, the flight's log would be lost
            if (folder / name).exists() or (folder / name).is_symlink():
                raise BadInputError(f"--out {folder}: {folder / name} is in the way of the flight log "
                                    "(choose another --out)")  # fmt: skip
        folder.mkdir(parents=True, exist_ok=True)
        lock_folder(folder)  # a second flight into this folder is refused, not mixed into this one's
        probe.write_text("ok")
        probe.unlink()
    except OSError as exc:
        raise BadInputError(f"--out {folder}: cannot write the flight log there ({exc.strerror or exc})") from None


def _traces(log: FlightLog) -> dict[str, np.ndarray]:
    n = len(log.steps)
    keys = ("drone_pos", "drone_vel", "pad_pos", "pad_vel", "target")
    arr = {k: np.array([s[k] for s in log.steps], np.float32).reshape(n, 1, 3) for k in keys}  # (n, 1, 3) [m, m/s]
    arr["wind_force"] = np.zeros((n, 1, 3), np.float32)
    arr["active"] = np.ones((n, 1), bool)
    arr["t_s"] = np.array([s["t_s"] for s in log.steps], float)  # (n,) [s]
    return arr


def _episode_row(log: FlightLog, arr: dict[str, np.ndarray]) -> dict:
    td, n = log.touchdown, len(log.steps)
    dv = arr["drone_vel"][:, 0]
    return {
        "episode": 0, "seed": 0, "outcome": log.outcome, "crash": log.reason if log.outcome == "crash" else "",
        "touchdown_offset_cm": td.get("offset_cm", np.nan), "rest_offset_cm": td.get("rest_offset_cm", np.nan),
        "touchdown_speed_mps": td.get("speed_mps", np.nan),
        "touchdown_vz_mps": td.get("vz_mps", np.nan), "touchdown_tilt_deg": td.get("tilt_deg", np.nan),
        "time_to_land_s": td.get("time_s", np.nan),
        "velocity_correlation": metrics.velocity_correlation(dv, arr["pad_vel"][:, 0]) if n else np.nan,
        "velocity_snap_mps": metrics.velocity_snap(dv, 50) if n else 0.0, "wind_fraction": 0.0,
    }  # fmt: skip


FLIGHT_LOG_CSV = "flight_log.csv"  # in the run's flight/ folder: the NanoBench column layout, for `tornado calibrate`


def nanobench_frame(log: FlightLog) -> pd.DataFrame:
    """The flight's steps in the NanoBench column layout (one row per loop iteration; SI, angles in degrees).

    Mocap gives position, orientation and (differentiated) velocity; the Crazyflie's log gives
    the onboard estimate, IMU, motor commands and battery; the setpoint is what the loop sent.
    """
    steps = log.steps
    if not steps:
        return pd.DataFrame()
    col = lambda key: np.array([s[key] for s in steps], float)  # noqa: E731
    t, pos = col("t_s"), col("drone_pos")
    return log_frame(
        t, pos=pos, quat=col("drone_quat"), vel=np.gradient(pos, t, axis=0) if len(t) > 1 else np.zeros_like(pos),
        acc_g=col("acc_g"), gyro=col("gyro"), motors=col("motor_pwm"),
        est=np.hstack([col("est_pos"), col("drone_vel")]), setpoint=col("target"), setpoint_yaw_deg=0.0,
        vbat_v=col("vbat_v"),
    )  # fmt: skip


def write_flight_run(
    log: FlightLog, folder: Path, profile: Profile, controller: dict, realism: str = "real flight"
) -> None:
    """Write ``log`` as a run folder under ``folder``; ``controller``: the agent's ``describe()``.

    ``realism``: what flew, for ``run.json`` (a real Crazyflie, or the emulated world's realism).
    """
    arr = _traces(log)
    table = pd.DataFrame([_episode_row(log, arr)], columns=list(runfolder.EPISODE_COLUMNS))
    summary = metrics.summarize(table, {})
    summary.update({
        "scenario": "FLIGHT", "controller": "agent", "exit_code": int(log.exit_code), "reason": log.reason,
        "events": log.events, "setpoint_rate_hz": log.setpoint_rate_hz(), "loop_jitter_ms": log.jitter_ms(),
        "mocap_to_setpoint_ms": log.latency_ms(),
    })  # fmt: skip
    runfolder.write_scenario(folder / "flight", profile, table, arr, summary)
    if log.steps:
        with writing(folder / "flight" / FLIGHT_LOG_CSV):  # a full disk names the file
            nanobench_frame(log).to_csv(folder / "flight" / FLIGHT_LOG_CSV, index=False)
    emulator = profile.flight.emulator if profile.flight is not None else None
    seed = emulator.seed if emulator is not None else None  # a dry run's world has one; a real flight none
    runfolder.write_run(folder, {"kind": "fly", "controller": "agent", "controller_config": controller,
                                 "realism": realism, "scenarios": ["FLIGHT"], "episodes": {"FLIGHT": 1},
                                 "seed": seed, "exit_code": int(log.exit_code),
                                 # the law as flown (`tornado fly --zero-residual / --guidance`), as eval records it
                                 "zero_residual": bool(controller.get("zero_residual", False)),
                                 "guidance_changes": controller.get("guidance_changes") or {}})  # fmt: skip
