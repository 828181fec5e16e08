"""Read a Crazyflie flight log and measure it: tracking, jitter, onboard estimate, battery and landing.

A log is a CSV (optionally gzip-compressed) with one row per sample and the NanoBench column layout (see
:data:`COLUMNS`): ``t`` [s], Vicon position ``px, py, pz`` [m], orientation ``qx..qw``, Vicon velocity
``vx, vy, vz`` [m/s], IMU ``imu_acc_*`` [g] and ``imu_gyro_*`` [rad/s], motor commands ``motor_motor_m1..m4``
[PWM 0-65535], onboard estimate ``est_stateEstimate_*`` [m, m/s], setpoint ``sp_ctrltarget_x/y/z`` [m] and
``sp_ctrltarget_yaw`` [deg], battery ``pwr_pm_vbat`` [V]. A simulator writing these columns is measured the same way:
only the columns are used, nothing about where the log came from.

Every figure is SI (m, s, m/s, V). Phases of a flight, as :func:`flight_metrics` finds them:

* motors on: the mean of the four motor commands is above :data:`MOTORS_ON_PWM`; take-off is the first such sample;
* airborne tracking: motors on and setpoint height at least half the highest setpoint height, from the first moment
  the drone is within :data:`NEAR_HEIGHT_M` of the setpoint height (or :data:`TRACK_FALLBACK_S` after take-off when
  that never happens) to the last such sample before the final descent;
* final descent: from the end of tracking to the last motors-on sample; the held landing setpoint is the median
  setpoint x/y over its last :data:`HELD_WINDOW_S` (samples whose setpoint is exactly 0, 0, 0 — the firmware's reset
  at shutdown — left out), so a trajectory that is still moving when it comes below half its height (a helix
  winding down) does not pull the held point along;
* rest: the last :data:`REST_WINDOW_S` of the log (a log should run on for a second or more after the drone
  settles); touchdown: the first sample after tracking whose height is within :data:`TOUCHDOWN_BAND_M` of the rest
  height (it catches both a powered touchdown and the drop when the motors stop above the floor);
* a lost onboard log: when the radio log stops, the dataset fills the onboard columns (motors, estimate, setpoint,
  battery) with a straight line to the end of the file; such a tail is found and left out, and a landing after it
  is not measured.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
import pandas as pd

from tornadodrone.env.world import quat_to_rpy
from tornadodrone.errors import BadInputError, why_not_a_file

MOTOR_COLUMNS: tuple[str, ...] = ("motor_motor_m1", "motor_motor_m2", "motor_motor_m3", "motor_motor_m4")
ESTIMATE_COLUMNS: tuple[str, ...] = (
    "est_stateEstimate_x",
    "est_stateEstimate_y",
    "est_stateEstimate_z",
    "est_stateEstimate_vx",
    "est_stateEstimate_vy",
    "est_stateEstimate_vz",
)
COLUMNS: tuple[str, ...] = (
    "t",
    "px",
    "py",
    "pz",
    "qx",
    "qy",
    "qz",
    "qw",
    "vx",
    "vy",
    "vz",
    "imu_acc_x",
    "imu_acc_y",
    "imu_acc_z",
    "imu_gyro_x",
    "imu_gyro_y",
    "imu_gyro_z",
    *MOTOR_COLUMNS,
    *ESTIMATE_COLUMNS,
    "sp_ctrltarget_x",
    "sp_ctrltarget_y",
    "sp_ctrltarget_z",
    "sp_ctrltarget_yaw",
    "pwr_pm_vbat",
)
"""Columns a flight log must have (others are kept but not used)."""

BATTERY_COLUMN = "pwr_pm_vbat"
MIN_ROWS = 200  # fewer samples than this (2 s at 100 Hz) is not a flight
MAX_ROWS = 720_000  # two hours at 100 Hz: a longer log is refused (a gzip bomb is read no further than this)
MOTORS_ON_PWM = 1000.0  # mean motor command [PWM] above which the motors count as running
HIGH_FRACTION = 0.5  # tracking needs a setpoint height >= this fraction of the highest setpoint height
NEAR_HEIGHT_M = 0.10  # tracking starts once |pz - setpoint z| is within this [m]
TRACK_FALLBACK_S = 3.0  # ... or this long after take-off [s] when the drone never gets that close
CLIMB_SETPOINT_M = 0.5  # did_not_climb looks at samples whose setpoint height is at least this [m]
GRID_DT_S = 0.01  # uniform grid [s] for the filters and the lag search
JITTER_CUTOFF_HZ = 1.0  # high-pass corner of the jitter filter [Hz]
JITTER_EDGE_S = 1.0  # filtered samples this close to either end of the tracking phase are left out [s]
LAG_SHIFTS = tuple(range(-5, 11))  # lag search, in GRID_DT_S steps: -50 ms .. +100 ms
LAG_MIN_SPEED_MPS = 0.05  # below this rms horizontal speed the lag is not measurable (NaN) [m/s]
VBAT_START_MARGIN_S = 0.5  # start voltage: samples up to this long before take-off [s]
VBAT_END_WINDOW_S = 0.5  # end voltage: median over the last this-long of the onboard log [s]
REST_WINDOW_S = 1.0  # rest pose: median over the last this-long of the log [s]
HELD_WINDOW_S = 0.5  # held landing setpoint: median over the last this-long of the final descent [s]
TOUCHDOWN_BAND_M = 0.01  # touchdown: first sample of the descent with pz <= rest z + this [m]
TOUCHDOWN_VZ_WINDOW_S = 0.1  # touchdown speed: most negative vz over this long up to touchdown [s]
LOST_MIN_S = 0.5  # an onboard log that turns into a straight line for this long with motors on was lost [s]
MAX_POSITION_M = 100.0  # a mocap position beyond this [m] is in other units (mm), not a flight arena's
SAMPLE_PERIOD_S = (1e-4, 0.1)  # the median spacing of t [s]: 10 kHz to 10 Hz; outside it t is not in seconds
MAX_STEP_S = 10.0  # a longer step of t is two logs, or a clock fault, not one flight [s]
MAX_GAP_S = 0.1  # missing samples (NaN) over at most this long are interpolated; a longer hole is refused [s]
QUAT_NORM_TOLERANCE = 0.1  # a mocap quaternion's norm within 1 +- this (rounding in the CSV), else no rotation
# Bounds beyond which a value is in other units or a fault, not a flight's. The onboard columns run off in a lost
# log's straight-line fill (B2_circle_medium_rep3 of the bundled NanoBench flights: motor commands to 1.9e6 PWM),
# so their bounds only keep out what no arithmetic should meet; the mocap's are physical.
_BOUNDS: tuple[tuple[tuple[str, ...], float, str], ...] = (
    (("px", "py", "pz"), MAX_POSITION_M, f"positions are in metres (within {MAX_POSITION_M:.0f} m)"),
    (("vx", "vy", "vz"), 100.0, "the mocap's velocities are in m/s (within 100 m/s)"),
    (COLUMNS[COLUMNS.index("imu_acc_x"):COLUMNS.index("sp_ctrltarget_yaw")], 1e9, "beyond any onboard reading"),
)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def _battery_filled(col: pd.Series, where: str) -> pd.Series:
    """The battery column with its gaps held: the power monitor samples at 10 Hz into a 100 Hz log, so rows before
    its first sample can be empty or 0 V (no reading yet; a drone at 0 V is not running), as NanoBench's own loader
    assumes. They take the next reading, later gaps the last one. A log with no reading at all is refused."""
    num = pd.to_numeric(col, errors="coerce") if not pd.api.types.is_numeric_dtype(col) else col.astype(float)
    text = num.isna() & col.notna() & ~col.astype(str).str.strip().str.lower().isin(["", "nan"])
    if text.any():  # a word, not a gap: _check_frame names it
        return col
    gaps = num.isna() | (num == 0.0)
    if gaps.all():
        raise BadInputError(f"{where}: column {BATTERY_COLUMN} has no battery reading (empty or 0 V throughout)")
    return num.mask(gaps).ffill().bfill()


def _check_frame(df: pd.DataFrame, where: str) -> pd.DataFrame:
    """The required columns of ``df`` as float64, checked (raises :class:`BadInputError` naming ``where``)."""
    missing = [c for c in COLUMNS if c not in df.columns]
    if missing:
        shown = ", ".join(missing[:6]) + (f" and {len(missing) - 6} more" if len(missing) > 6 else "")
        raise BadInputError(f"{where}: missing column(s) {shown}")
    twice = [c for c in COLUMNS if f"{c}.1" in df.columns]  # pandas renames a repeated header name c.1
    if twice:
        raise BadInputError(f"{where}: column {twice[0]} appears twice (which one is the flight's?)")
    out = df.copy()
    out[BATTERY_COLUMN] = _battery_filled(out[BATTERY_COLUMN], where)
    for c in COLUMNS:
        col = out[c]
        if not pd.api.types.is_numeric_dtype(col) or pd.api.types.is_bool_dtype(col):
            num = pd.to_numeric(col, errors="coerce")
            bad = num.isna() & col.notna()
            if bad.any():
                row = int(np.flatnonzero(bad.to_numpy())[0])
                raise BadInputError(f"{where}: column {c} has a non-numeric value {str(col.iloc[row])!r} at row {row}")
            col = num
        values = col.to_numpy(dtype=float)
        if np.isinf(values).any():
            row = int(np.flatnonzero(np.isinf(values))[0])
            raise BadInputError(f"{where}: column {c} has an infinite value at row {row}")
        if np.isnan(values).any():
            values = _gaps_filled(values, out["t"].to_numpy(dtype=float), c, where)
        out[c] = values
    if len(out) < MIN_ROWS:
        raise BadInputError(f"{where}: only {len(out)} rows, a flight log needs at least {MIN_ROWS}")
    dt = np.diff(out["t"].to_numpy())
    if (dt <= 0).any():
        row = int(np.flatnonzero(dt <= 0)[0]) + 1
        raise BadInputError(f"{where}: time t does not increase at row {row}")
    period = float(np.median(dt))
    if not SAMPLE_PERIOD_S[0] <= period <= SAMPLE_PERIOD_S[1]:
        raise BadInputError(f"{where}: t advances {period:.4g} per row (median); t must be in seconds, "
                            f"sampled at 10 Hz to 10 kHz")  # fmt: skip
    jump = float(dt.max())
    if jump > MAX_STEP_S:
        row = int(np.argmax(dt)) + 1
        raise BadInputError(f"{where}: t jumps by {jump:.4g} s at row {row}; a flight log has no gap over "
                            f"{MAX_STEP_S:.0f} s")  # fmt: skip
    for columns, bound, what in _BOUNDS:
        for c in columns:
            far = np.abs(out[c].to_numpy()) > bound
            if far.any():
                row = int(np.flatnonzero(far)[0])
                raise BadInputError(f"{where}: column {c} reads {out[c].iloc[row]:.4g} at row {row}; {what}")
    with np.errstate(over="ignore"):  # a norm of 1e300 overflows to inf, which is refused below all the same
        norm = np.linalg.norm(out[["qx", "qy", "qz", "qw"]].to_numpy(), axis=1)
    bad = np.abs(norm - 1.0) > QUAT_NORM_TOLERANCE
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise BadInputError(f"{where}: qx, qy, qz, qw at row {row} are no rotation (norm {norm[row]:.4g}, want 1)")
    return out


def _gaps_filled(values: np.ndarray, t_s: np.ndarray, column: str, where: str) -> np.ndarray:
    """``values`` with its missing samples interpolated linearly in ``t_s`` (the nearest reading at either end),
    where no run of them lasts longer than :data:`MAX_GAP_S`; :class:`BadInputError` naming the longest else.

    A mocap system drops a frame now and then (an occluded marker); a few lost samples of a 100 Hz log change no
    figure, but a longer hole would be made up, not measured."""
    if column == "t" or not np.isfinite(t_s).all():
        row = int(np.flatnonzero(np.isnan(values))[0])
        raise BadInputError(f"{where}: column {column} has a missing value at row {row}")
    missing = np.isnan(values)
    if missing.all():
        raise BadInputError(f"{where}: column {column} has no value")
    edges = np.flatnonzero(np.diff(np.concatenate([[0], missing.astype(np.int8), [0]])))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):  # runs [start, stop) of missing samples
        span = t_s[min(stop, len(t_s) - 1)] - t_s[max(start - 1, 0)]
        if span > MAX_GAP_S:
            raise BadInputError(f"{where}: column {column} has {stop - start} missing values from row {start} "
                                f"({span:.2f} s); a log may lose at most {MAX_GAP_S} s at a time")  # fmt: skip
    keep = ~missing
    return np.interp(t_s, t_s[keep], values[keep])


def on_uniform_grid(df: pd.DataFrame, dt_s: float, where: str = "log") -> pd.DataFrame:
    """``df`` (a checked log, ``t`` from 0) resampled to one row every ``dt_s`` [s], or ``df`` itself when its
    median spacing is already within 2 % of ``dt_s``.

    A replay flies one log row per world step of ``dt_s``, so a log at another rate would fly its setpoints
    too fast or too slow. The required :data:`COLUMNS` are interpolated linearly, the quaternion along the
    shorter way (its sign made continuous first, since ``q`` and ``-q`` are one attitude) and renormalised;
    other columns are dropped. Isolated gaps in a log at the right rate (a lost sample) are left as they are.
    """
    t = df["t"].to_numpy()
    if abs(float(np.median(np.diff(t))) - dt_s) <= 0.02 * dt_s:
        return df
    grid = np.arange(0.0, t[-1] + 0.5 * dt_s, dt_s)
    if len(grid) < MIN_ROWS:
        raise BadInputError(f"{where}: {len(grid)} rows at {1 / dt_s:.0f} Hz, a flight log needs at least {MIN_ROWS}")
    quat_cols = ["qx", "qy", "qz", "qw"]
    q = df[quat_cols].to_numpy()
    turned = np.logical_xor.accumulate(np.concatenate([[False], np.sum(q[1:] * q[:-1], axis=1) < 0]))
    q = np.where(turned[:, None], -q, q)
    out = pd.DataFrame({c: np.interp(grid, t, df[c].to_numpy()) for c in COLUMNS if c not in ("t", *quat_cols)})
    q = np.stack([np.interp(grid, t, q[:, j]) for j in range(4)], axis=1)
    out[quat_cols] = q / np.linalg.norm(q, axis=1, keepdims=True)
    out.insert(0, "t", grid)
    return out[list(COLUMNS)]


def log_frame(
    t: np.ndarray, *, pos: np.ndarray, quat: np.ndarray, vel: np.ndarray, acc_g: np.ndarray, gyro: np.ndarray,
    motors: np.ndarray, est: np.ndarray, setpoint: np.ndarray, setpoint_yaw_deg: np.ndarray | float,
    vbat_v: np.ndarray,
) -> pd.DataFrame:  # fmt: skip
    """A flight log in this layout from its arrays, one row per sample: what a simulator or a flight writes.

    ``t`` (k,) [s]; ``pos``, ``vel`` (k, 3) [m, m/s, world]; ``quat`` (k, 4) scalar-last (roll, pitch,
    yaw in degrees are derived from it); ``acc_g`` (k, 3) [g, body]; ``gyro`` (k, 3) [rad/s, body];
    ``motors`` (k, 4) [counts]; ``est`` (k, 6) onboard ``[p, v]``; ``setpoint`` (k, 3) [m];
    ``vbat_v`` (k,) [V].
    """
    rpy = np.degrees(quat_to_rpy(quat))
    cols: dict[str, np.ndarray | float] = {"t": t}
    cols |= {f"p{a}": pos[:, j] for j, a in enumerate("xyz")}
    cols |= {q: quat[:, j] for j, q in enumerate(("qx", "qy", "qz", "qw"))}
    cols |= {"roll": rpy[:, 0], "pitch": rpy[:, 1], "yaw": rpy[:, 2]}
    cols |= {f"v{a}": vel[:, j] for j, a in enumerate("xyz")}
    cols |= {f"imu_acc_{a}": acc_g[:, j] for j, a in enumerate("xyz")}
    cols |= {f"imu_gyro_{a}": gyro[:, j] for j, a in enumerate("xyz")}
    cols |= {c: motors[:, j] for j, c in enumerate(MOTOR_COLUMNS)}
    cols |= {c: est[:, j] for j, c in enumerate(ESTIMATE_COLUMNS)}
    cols |= {f"sp_ctrltarget_{a}": setpoint[:, j] for j, a in enumerate("xyz")}
    cols |= {"sp_ctrltarget_yaw": setpoint_yaw_deg, "pwr_pm_vbat": vbat_v}
    return pd.DataFrame(cols)


def tracking_mask(df: pd.DataFrame, m: FlightMetrics) -> np.ndarray:
    """(rows,) bool: the rows of ``df`` in the airborne tracking phase that :func:`flight_metrics` found (``m``)."""
    t = df["t"].to_numpy()
    return (t >= m.track_start_s) & (t <= m.track_end_s)


def read_flight(path: Path | str) -> pd.DataFrame:
    """Read one flight log (``.csv`` or ``.csv.gz``) and return it with ``t`` shifted to start at 0 s.

    The required :data:`COLUMNS` come back as float64; other columns are kept as read. A missing, unreadable or
    corrupt file, a missing or repeated column, a non-numeric or infinite value, missing values over more than
    :data:`MAX_GAP_S` at a stretch (shorter gaps are interpolated in time; the battery's hold the nearest reading),
    fewer than :data:`MIN_ROWS` rows, a time that does not increase or jumps by more than :data:`MAX_STEP_S`, a
    value beyond its column's bound (:data:`_BOUNDS`) or a quaternion whose norm is not 1 raise
    :class:`~tornadodrone.errors.BadInputError` with one line naming the file.
    """
    where = str(path)
    p = Path(path)
    name = p.name.lower()
    if not (name.endswith(".csv") or name.endswith(".csv.gz")):
        raise BadInputError(f"{where}: not a .csv or .csv.gz file")
    if not p.exists():
        raise BadInputError(f"{where}: {why_not_a_file(p, 'no such file')}")
    if not p.is_file():
        raise BadInputError(f"{where}: not a file")
    try:
        df = pd.read_csv(p, compression="gzip" if name.endswith(".gz") else None, low_memory=False,
                         nrows=MAX_ROWS + 1)  # fmt: skip
    except pd.errors.EmptyDataError:
        raise BadInputError(f"{where}: empty file") from None
    except (OSError, EOFError, ValueError, UnicodeDecodeError, zlib.error, pd.errors.ParserError) as exc:
        raise BadInputError(f"{where}: cannot read it as CSV ({_one_line(exc)})") from None
    if len(df) > MAX_ROWS:
        raise BadInputError(f"{where}: more than {MAX_ROWS} rows: not one flight")
    out = _check_frame(df, where)
    out["t"] = out["t"] - out["t"].iloc[0]
    return out.reset_index(drop=True)


@dataclass(frozen=True)
class FlightMetrics:
    """What :func:`flight_metrics` measures on one flight. SI units; NaN where a figure cannot be measured."""

    name: str
    n_samples: int
    duration_s: float  # last t - first t [s]
    did_not_climb: bool  # mean pz < half the mean setpoint z over motors-on samples with setpoint z >= 0.5 m
    onboard_lost_s: float  # time [s] from which the onboard columns are a straight-line fill (log lost); NaN if not
    takeoff_s: float  # first motors-on sample [s]
    track_start_s: float  # start of the airborne tracking phase [s]
    track_end_s: float  # end of the airborne tracking phase [s]
    track_speed_mean_mps: float  # mean horizontal Vicon speed during tracking [m/s]
    # tracking error |Vicon position - setpoint| during tracking [m]
    track_x_mean_m: float
    track_x_p90_m: float
    track_y_mean_m: float
    track_y_p90_m: float
    track_z_mean_m: float
    track_z_p90_m: float
    track_xy_mean_m: float  # horizontal (x-y norm)
    track_xy_p90_m: float
    # rms of the Vicon position above JITTER_CUTOFF_HZ during tracking [m]; xy = sqrt(mean of the two squares)
    jitter_x_m: float
    jitter_y_m: float
    jitter_xy_m: float
    # onboard estimate vs Vicon during tracking: horizontal distance [m] and lag (positive: the estimate trails) [s]
    est_xy_mean_m: float
    est_xy_p90_m: float
    est_lag_s: float
    # battery [V]
    vbat_start_v: float  # motors off, before take-off
    vbat_flight_median_v: float  # motors on
    vbat_flight_min_v: float  # motors on
    vbat_end_v: float  # median over the last VBAT_END_WINDOW_S of the log; NaN when the onboard log was lost
    # landing
    landing_sp_x_m: float  # held landing setpoint x [m]
    landing_sp_y_m: float  # held landing setpoint y [m]
    touchdown_s: float  # first sample of the final descent within TOUCHDOWN_BAND_M of the rest height [s]
    touchdown_offset_m: float  # horizontal distance of Vicon x/y from the held setpoint at touchdown [m]
    rest_offset_m: float  # the same at rest (median over the last REST_WINDOW_S of the log) [m]
    slide_m: float  # horizontal distance between the touchdown and rest positions [m]
    bounce_m: float  # largest rise of pz above its touchdown value after touchdown [m]
    touchdown_vz_mps: float  # most negative Vicon vz over TOUCHDOWN_VZ_WINDOW_S up to touchdown [m/s]


TRACKING_FIGURES: tuple[str, ...] = (
    "track_speed_mean_mps",
    "track_x_mean_m",
    "track_x_p90_m",
    "track_y_mean_m",
    "track_y_p90_m",
    "track_z_mean_m",
    "track_z_p90_m",
    "track_xy_mean_m",
    "track_xy_p90_m",
    "jitter_x_m",
    "jitter_y_m",
    "jitter_xy_m",
    "est_xy_mean_m",
    "est_xy_p90_m",
    "est_lag_s",
)
"""Figures :func:`summary` takes only from flights that climbed (``did_not_climb`` false)."""

OTHER_FIGURES: tuple[str, ...] = (
    "duration_s",
    "vbat_start_v",
    "vbat_flight_median_v",
    "vbat_flight_min_v",
    "vbat_end_v",
    "touchdown_offset_m",
    "rest_offset_m",
    "slide_m",
    "bounce_m",
    "touchdown_vz_mps",
)
"""Figures :func:`summary` takes from every flight."""

BOOTSTRAP_FIGURES: tuple[str, ...] = ("touchdown_offset_m", "rest_offset_m")
"""Figures whose mean over flights :func:`summary` gives a bootstrap 95 % interval for."""


def _onboard_lost_index(t: np.ndarray, onboard: np.ndarray, motors_on: np.ndarray) -> int | None:
    """Index of the first sample of a lost onboard log, or None.

    When the radio log stops, the dataset fills the onboard columns with a straight line in time to the end of the
    file (the motor commands then run outside 0-65535). Such a fill is a trailing run in which every onboard column
    keeps its slope; a real log never does that with motors running for :data:`LOST_MIN_S`, because the IMU and
    the estimate are noisy. A straight run after the motors stopped is a drone at rest and is kept.
    """
    dt = np.diff(t)
    slope = np.diff(onboard, axis=0) / dt[:, None]
    change = np.abs(np.diff(slope, axis=0))
    # CSV values carry about 6 decimals: allow that rounding on top of a 1 % relative tolerance.
    tol = 1e-2 * (np.abs(slope[1:]) + np.abs(slope[:-1])) + 4e-6 / dt[1:, None]
    straight = (change <= tol).all(axis=1)  # straight[i]: samples i, i+1, i+2 lie on one line
    k = len(straight)
    while k > 0 and straight[k - 1]:
        k -= 1
    if k == len(straight):
        return None
    last_real = k  # samples last_real .. end lie on one line; last_real itself is the last logged sample
    if t[-1] - t[last_real] < LOST_MIN_S or not motors_on[last_real]:
        return None
    return last_real + 1


def _parabolic_vertex(cost: np.ndarray) -> float:
    """Position (in index units) of the minimum of ``cost``, refined by a parabola through its neighbours."""
    k = int(np.argmin(cost))
    if 0 < k < len(cost) - 1:
        a, b, c = cost[k - 1], cost[k], cost[k + 1]
        den = a - 2.0 * b + c
        if den > 0:
            return k + 0.5 * (a - c) / den
    return float(k)


def _grid(t: np.ndarray, t0: float, t1: float, *series: np.ndarray) -> tuple[np.ndarray, ...]:
    """``series`` linearly interpolated onto a uniform :data:`GRID_DT_S` grid from ``t0`` to ``t1``."""
    g = t0 + GRID_DT_S * np.arange(int(math.floor((t1 - t0) / GRID_DT_S)) + 1)
    return (g, *(np.interp(g, t, s) for s in series))


def _jitter(t: np.ndarray, x: np.ndarray, y: np.ndarray, t0: float, t1: float) -> tuple[float, float, float]:
    """Rms [m] of x and y above :data:`JITTER_CUTOFF_HZ` between ``t0`` and ``t1``, and their xy combination."""
    if t1 - t0 < 2.0 * JITTER_EDGE_S + 1.0:
        return math.nan, math.nan, math.nan
    from scipy import signal  # here, not at the top: it takes about a second to import, and flights never filter

    _, gx, gy = _grid(t, t0, t1, x, y)
    sos = signal.butter(2, JITTER_CUTOFF_HZ, btype="highpass", fs=1.0 / GRID_DT_S, output="sos")
    edge = int(round(JITTER_EDGE_S / GRID_DT_S))
    hx = signal.sosfiltfilt(sos, gx)[edge:-edge]
    hy = signal.sosfiltfilt(sos, gy)[edge:-edge]
    jx = float(np.sqrt(np.mean(hx**2)))
    jy = float(np.sqrt(np.mean(hy**2)))
    return jx, jy, float(np.sqrt(0.5 * (jx**2 + jy**2)))


def _estimate_lag(t: np.ndarray, df: pd.DataFrame, t0: float, t1: float) -> float:
    """Delay [s] of the onboard x/y estimate behind Vicon between ``t0`` and ``t1`` (positive: estimate trails).

    For each shift k in :data:`LAG_SHIFTS` the cost is the mean horizontal distance between the estimate at t and
    Vicon at t - k*GRID_DT_S, after removing the median offset between the two; the best shift is refined by a
    parabola through its neighbours.

    Position is used, not velocity: the onboard velocity is a filter state with its own dynamics while the Vicon
    velocity is a smoothed derivative, so aligning the two measures the filters, not the delay (on the real flights
    it comes out near 0). Position is used whole, not high-passed: the delay shows as the error -v*lag, which is as
    slow as the trajectory, so removing the low-frequency part removes the signal and leaves log-timing noise. Only
    a constant offset is removed. The mean distance (not the mean square) is used because the onboard samples'
    timestamps jitter: a real log has stretches where the estimate is 80 ms late or early, and squares let those
    stretches decide the answer. The search runs to -50 ms because some real logs put the estimate ahead of Vicon.
    NaN when the drone hardly moves (rms speed below :data:`LAG_MIN_SPEED_MPS`) or the best shift is at an end of
    the search.
    """
    if t1 - t0 < 2.0:
        return math.nan
    _, px, py, ex, ey = _grid(
        t, t0, t1, *(df[c].to_numpy() for c in ("px", "py", "est_stateEstimate_x", "est_stateEstimate_y"))
    )
    speed = np.hypot(np.gradient(px, GRID_DT_S), np.gradient(py, GRID_DT_S))
    if float(np.sqrt(np.mean(speed**2))) < LAG_MIN_SPEED_MPS:
        return math.nan
    m = max(abs(k) for k in LAG_SHIFTS)
    n = len(px)
    cost = []
    for k in LAG_SHIFTS:
        dx = ex[m : n - m] - px[m - k : n - m - k]
        dy = ey[m : n - m] - py[m - k : n - m - k]
        cost.append(float(np.mean(np.hypot(dx - np.median(dx), dy - np.median(dy)))))
    best = _parabolic_vertex(np.asarray(cost))
    if best <= 0 or best >= len(LAG_SHIFTS) - 1:
        return math.nan  # the best shift is at an end of the search: the lag is outside it, not measured
    return (LAG_SHIFTS[0] + best) * GRID_DT_S


def _mean_p90(values: np.ndarray) -> tuple[float, float]:
    if values.size == 0:
        return math.nan, math.nan
    return float(np.mean(values)), float(np.percentile(values, 90))


def flight_metrics(df: pd.DataFrame, name: str = "") -> FlightMetrics:
    """Measure one flight log (as :func:`read_flight` returns it, or a simulated log with the same columns).

    See the module docstring for the phases. Figures that need a phase the log lacks (no final descent, an onboard
    log lost before landing, no motion to time the estimate against) are NaN. A log without the required columns,
    or whose motors never run, raises :class:`~tornadodrone.errors.BadInputError`.
    """
    where = name or "flight log"
    d = _check_frame(df, where).reset_index(drop=True)
    t = d["t"].to_numpy() - float(d["t"].iloc[0])
    n = len(t)
    px, py, pz = (d[c].to_numpy() for c in ("px", "py", "pz"))
    spx, spy, spz = (d[c].to_numpy() for c in ("sp_ctrltarget_x", "sp_ctrltarget_y", "sp_ctrltarget_z"))
    vbat = d["pwr_pm_vbat"].to_numpy()
    motors_raw = d[list(MOTOR_COLUMNS)].to_numpy().mean(axis=1) > MOTORS_ON_PWM

    onboard_cols = [*MOTOR_COLUMNS, *ESTIMATE_COLUMNS[:3], "imu_acc_x", "imu_acc_y", "imu_acc_z"]
    lost = _onboard_lost_index(t, d[onboard_cols].to_numpy(), motors_raw)
    valid = np.ones(n, dtype=bool)
    if lost is not None:
        valid[lost:] = False
    on = motors_raw & valid
    if not on.any():
        raise BadInputError(f"{where}: the motors never run (mean motor command never above {MOTORS_ON_PWM:g})")
    on_idx = np.flatnonzero(on)
    i_takeoff, i_last_on = int(on_idx[0]), int(on_idx[-1])

    climb = on & (spz >= CLIMB_SETPOINT_M)
    did_not_climb = bool(climb.any() and np.mean(pz[climb]) < 0.5 * np.mean(spz[climb]))

    # Airborne tracking phase.
    high = on & (spz >= HIGH_FRACTION * float(np.max(spz[on])))
    track = np.zeros(n, dtype=bool)
    i_track0 = i_track1 = -1
    if high.any():
        high_idx = np.flatnonzero(high)
        i_track1 = int(high_idx[-1])
        near = high_idx[np.abs(pz[high_idx] - spz[high_idx]) <= NEAR_HEIGHT_M]
        if near.size:
            i_track0 = int(near[0])
        else:
            late = high_idx[t[high_idx] >= t[i_takeoff] + TRACK_FALLBACK_S]
            i_track0 = int(late[0]) if late.size else i_track1
        track[i_track0 : i_track1 + 1] = high[i_track0 : i_track1 + 1]
    tt = np.flatnonzero(track)

    ex = np.abs(px[tt] - spx[tt])
    ey = np.abs(py[tt] - spy[tt])
    ez = np.abs(pz[tt] - spz[tt])
    exy = np.hypot(ex, ey)
    est = np.hypot(d["est_stateEstimate_x"].to_numpy()[tt] - px[tt], d["est_stateEstimate_y"].to_numpy()[tt] - py[tt])
    speed = np.hypot(d["vx"].to_numpy()[tt], d["vy"].to_numpy()[tt])
    if tt.size:
        t0, t1 = float(t[i_track0]), float(t[i_track1])
        jx, jy, jxy = _jitter(t, px, py, t0, t1)
        lag = _estimate_lag(t, d, t0, t1)
    else:
        t0 = t1 = jx = jy = jxy = lag = math.nan

    # Battery.
    before = np.flatnonzero(t <= t[i_takeoff] - VBAT_START_MARGIN_S)
    vbat_start = float(np.median(vbat[before])) if before.size else float(vbat[0])
    valid_idx = np.flatnonzero(valid)
    t_valid_end = float(t[valid_idx[-1]])
    end = valid_idx[t[valid_idx] >= t_valid_end - VBAT_END_WINDOW_S]
    vbat_end = float(np.median(vbat[end])) if lost is None else math.nan

    landing = _landing(t, d, on, i_track1, i_last_on, lost)

    return FlightMetrics(
        name=name,
        n_samples=n,
        duration_s=float(t[-1]),
        did_not_climb=did_not_climb,
        onboard_lost_s=float(t[lost]) if lost is not None else math.nan,
        takeoff_s=float(t[i_takeoff]),
        track_start_s=t0,
        track_end_s=t1,
        track_speed_mean_mps=float(np.mean(speed)) if speed.size else math.nan,
        track_x_mean_m=_mean_p90(ex)[0],
        track_x_p90_m=_mean_p90(ex)[1],
        track_y_mean_m=_mean_p90(ey)[0],
        track_y_p90_m=_mean_p90(ey)[1],
        track_z_mean_m=_mean_p90(ez)[0],
        track_z_p90_m=_mean_p90(ez)[1],
        track_xy_mean_m=_mean_p90(exy)[0],
        track_xy_p90_m=_mean_p90(exy)[1],
        jitter_x_m=jx,
        jitter_y_m=jy,
        jitter_xy_m=jxy,
        est_xy_mean_m=_mean_p90(est)[0],
        est_xy_p90_m=_mean_p90(est)[1],
        est_lag_s=lag,
        vbat_start_v=vbat_start,
        vbat_flight_median_v=float(np.median(vbat[on])),
        vbat_flight_min_v=float(np.min(vbat[on])),
        vbat_end_v=vbat_end,
        **landing,
    )


_LANDING_FIELDS = (
    "landing_sp_x_m",
    "landing_sp_y_m",
    "touchdown_s",
    "touchdown_offset_m",
    "rest_offset_m",
    "slide_m",
    "bounce_m",
    "touchdown_vz_mps",
)


def _landing(
    t: np.ndarray, d: pd.DataFrame, on: np.ndarray, i_track1: int, i_last_on: int, lost: int | None
) -> dict[str, float]:
    """Landing figures (see :class:`FlightMetrics`); all NaN without a final descent or with a lost onboard log."""
    out = dict.fromkeys(_LANDING_FIELDS, math.nan)
    if lost is not None or i_track1 < 0 or i_last_on <= i_track1:
        return out
    px, py, pz, vz = (d[c].to_numpy() for c in ("px", "py", "pz", "vz"))
    spx, spy, spz = (d[c].to_numpy() for c in ("sp_ctrltarget_x", "sp_ctrltarget_y", "sp_ctrltarget_z"))
    descent = np.arange(i_track1 + 1, i_last_on + 1)
    descent = descent[on[descent]]
    held = descent[~((spx[descent] == 0.0) & (spy[descent] == 0.0) & (spz[descent] == 0.0))]
    if held.size == 0:
        held = descent
    held = held[t[held] >= t[held[-1]] - HELD_WINDOW_S]
    hx, hy = float(np.median(spx[held])), float(np.median(spy[held]))
    out["landing_sp_x_m"], out["landing_sp_y_m"] = hx, hy

    rest = t >= t[-1] - REST_WINDOW_S
    rx, ry, rz = float(np.median(px[rest])), float(np.median(py[rest])), float(np.median(pz[rest]))
    out["rest_offset_m"] = float(math.hypot(rx - hx, ry - hy))

    after = np.arange(i_track1 + 1, len(t))
    down = after[pz[after] <= rz + TOUCHDOWN_BAND_M]
    if down.size == 0:
        return out
    i = int(down[0])
    out["touchdown_s"] = float(t[i])
    out["touchdown_offset_m"] = float(math.hypot(px[i] - hx, py[i] - hy))
    out["slide_m"] = float(math.hypot(rx - px[i], ry - py[i]))
    out["bounce_m"] = float(max(0.0, float(np.max(pz[i:])) - pz[i]))
    window = (t >= t[i] - TOUCHDOWN_VZ_WINDOW_S) & (t <= t[i])
    out["touchdown_vz_mps"] = float(np.min(vz[window]))
    return out


def metrics_table(metrics: Sequence[FlightMetrics]) -> pd.DataFrame:
    """One row per flight, one column per :class:`FlightMetrics` field, indexed by flight name."""
    rows = [asdict(m) for m in metrics]
    table = pd.DataFrame(rows, columns=[f.name for f in fields(FlightMetrics)])
    return table.set_index("name")


def bootstrap_mean_ci(
    values: Sequence[float] | np.ndarray, n_resamples: int = 2000, level: float = 0.95, seed: int = 0
) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``values`` (NaNs dropped): resample with replacement using
    ``numpy.random.default_rng(seed)``. (NaN, NaN) without values."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    means = rng.choice(v, size=(n_resamples, v.size), replace=True).mean(axis=1)
    tail = 50.0 * (1.0 - level)
    lo, hi = np.percentile(means, [tail, 100.0 - tail])
    return float(lo), float(hi)


def _nanmedian(values: np.ndarray) -> float:
    v = values[np.isfinite(values)]
    return float(np.median(v)) if v.size else math.nan


def summary(metrics: Sequence[FlightMetrics]) -> dict[str, object]:
    """Medians over flights and the interval of the mean landing offsets.

    Returns ``{"n_flights", "n_climbed", "median": {figure: value}, "mean": {figure: value},
    "ci95": {figure: (low, high)}}``: medians of every figure in :data:`TRACKING_FIGURES` (flights that climbed
    only) and :data:`OTHER_FIGURES` (all flights), NaNs ignored; for :data:`BOOTSTRAP_FIGURES` the mean over flights
    and its 95 % percentile-bootstrap interval (2000 resamples of the flights, ``default_rng(0)``). Units as in
    :class:`FlightMetrics`.
    """
    table = metrics_table(metrics)
    climbed = table[~table["did_not_climb"].astype(bool)]
    median: dict[str, float] = {}
    for f in TRACKING_FIGURES:
        median[f] = _nanmedian(climbed[f].to_numpy(dtype=float))
    for f in OTHER_FIGURES:
        median[f] = _nanmedian(table[f].to_numpy(dtype=float))
    mean: dict[str, float] = {}
    ci95: dict[str, tuple[float, float]] = {}
    for f in BOOTSTRAP_FIGURES:
        v = table[f].to_numpy(dtype=float)
        v = v[np.isfinite(v)]
        mean[f] = float(np.mean(v)) if v.size else math.nan
        ci95[f] = bootstrap_mean_ci(v)
    return {"n_flights": len(table), "n_climbed": len(climbed), "median": median, "mean": mean, "ci95": ci95}
