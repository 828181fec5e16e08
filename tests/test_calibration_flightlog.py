"""Reading and measuring Crazyflie flight logs: three real NanoBench flights, a synthetic log with known answers,
and bad input."""

from __future__ import annotations

import gzip
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tornadodrone.calibration import flightlog as fl
from tornadodrone.calibration.flightlog import (
    COLUMNS,
    ESTIMATE_COLUMNS,
    HELD_WINDOW_S,
    MOTOR_COLUMNS,
    FlightMetrics,
    bootstrap_mean_ci,
    flight_metrics,
    metrics_table,
    read_flight,
    summary,
)
from tornadodrone.errors import BadInputError, ExitCode

DATA = Path(__file__).parent / "data" / "nanobench"
CIRCLE = "B2_circle_slow_rep1"
FIGURE8 = "B3_figure8_medium_rep1"
RAMP = "B6_linear_ramp_rep1"
FLIGHTS = (CIRCLE, FIGURE8, RAMP)


@pytest.fixture(scope="module")
def real() -> dict[str, tuple[pd.DataFrame, FlightMetrics]]:
    out = {}
    for name in FLIGHTS:
        df = read_flight(DATA / f"{name}.csv.gz")
        out[name] = (df, flight_metrics(df, name))
    return out


# --- real flights ---------------------------------------------------------------------------------------------


def test_the_shipped_flights_come_with_their_license_and_readme():
    assert (DATA / "LICENSE").read_text().startswith("BSD 3-Clause License")
    readme = (DATA / "README.md").read_text()
    assert "d45bc5a" in readme and "2603.09908" in readme
    for name in FLIGHTS:
        assert f"{name}.csv.gz" in readme


@pytest.mark.parametrize("name", FLIGHTS)
def test_read_flight_reads_each_shipped_flight(real, name):
    df, _ = real[name]
    assert set(COLUMNS) <= set(df.columns)
    assert len(df) > 2000
    assert df["t"].iloc[0] == 0.0
    assert (np.diff(df["t"].to_numpy()) > 0).all()
    assert 20.0 < df["t"].iloc[-1] < 40.0
    assert all(df[c].dtype == np.float64 for c in COLUMNS)
    # the drone starts and ends on the floor
    assert df["pz"].iloc[0] < 0.1 and df["pz"].iloc[-1] < 0.1


@pytest.mark.parametrize("name", [CIRCLE, FIGURE8])
def test_metrics_of_a_real_flight_are_plausible(real, name):
    _, m = real[name]
    assert not m.did_not_climb
    assert math.isnan(m.onboard_lost_s)
    assert 1.5 < m.takeoff_s < 2.5 and m.takeoff_s < m.track_start_s < m.takeoff_s + 4.0
    assert m.track_end_s - m.track_start_s > 14.0
    assert 0.3 < m.track_speed_mean_mps < 1.0
    # the PID trails the moving setpoint by tens of centimetres; height within a few centimetres on average
    assert 0.1 < m.track_xy_mean_m < 0.6 and m.track_xy_p90_m > m.track_xy_mean_m
    assert m.track_z_mean_m < 0.1
    assert 0.0005 < m.jitter_xy_m < 0.01
    assert 0.005 < m.est_xy_mean_m < 0.05
    assert 0.005 < m.est_lag_s < 0.05, m.est_lag_s
    assert m.vbat_flight_min_v < m.vbat_flight_median_v < m.vbat_start_v
    assert 3.8 < m.vbat_start_v < 4.3 and 3.0 < m.vbat_flight_median_v < 3.7
    assert m.touchdown_offset_m < 0.1
    assert 0.0 <= m.rest_offset_m < 0.1
    assert m.slide_m < 0.1 and 0.0 <= m.bounce_m < 0.2
    assert -2.0 < m.touchdown_vz_mps < -0.1
    assert m.track_end_s < m.touchdown_s < m.duration_s - 1.0


def test_the_held_landing_setpoint_is_the_one_before_the_setpoint_zeroes(real):
    _, m = real[CIRCLE]
    assert m.landing_sp_x_m == pytest.approx(0.4813, abs=1e-3)
    assert m.landing_sp_y_m == pytest.approx(0.8972, abs=1e-3)
    _, m = real[FIGURE8]
    assert m.landing_sp_x_m == pytest.approx(-0.4486, abs=1e-3)
    assert m.landing_sp_y_m == pytest.approx(0.3494, abs=1e-3)


def test_the_ramp_flight_that_never_climbed_is_flagged(real):
    df, m = real[RAMP]
    assert m.did_not_climb
    assert df["pz"].max() < 0.25
    assert m.vbat_flight_median_v < 3.2  # its battery sags hard under load
    # its landing is still measured
    assert m.touchdown_offset_m < 0.1 and np.isfinite(m.rest_offset_m)


def test_summary_leaves_the_flight_that_did_not_climb_out_of_the_tracking_figures(real):
    ms = [real[n][1] for n in FLIGHTS]
    s = summary(ms)
    assert s["n_flights"] == 3 and s["n_climbed"] == 2
    climbed = [real[CIRCLE][1], real[FIGURE8][1]]
    assert s["median"]["track_xy_mean_m"] == pytest.approx(np.median([m.track_xy_mean_m for m in climbed]))
    assert s["median"]["jitter_xy_m"] == pytest.approx(np.median([m.jitter_xy_m for m in climbed]))
    assert s["median"]["est_lag_s"] == pytest.approx(np.median([m.est_lag_s for m in climbed]))
    assert s["median"]["rest_offset_m"] == pytest.approx(np.median([m.rest_offset_m for m in ms]))
    for f in ("touchdown_offset_m", "rest_offset_m"):
        lo, hi = s["ci95"][f]
        assert lo <= s["mean"][f] <= hi
        assert s["mean"][f] == pytest.approx(np.mean([getattr(m, f) for m in ms]))
    table = metrics_table(ms)
    assert list(table.index) == list(FLIGHTS)
    assert table.loc[RAMP, "did_not_climb"]


def test_bootstrap_interval_is_seeded_and_brackets_the_mean():
    v = [0.01, 0.02, 0.015, 0.03, 0.012, math.nan]
    lo, hi = bootstrap_mean_ci(v)
    assert (lo, hi) == bootstrap_mean_ci(v)
    assert lo < np.nanmean(v) < hi
    assert min(v[:-1]) <= lo and hi <= max(v[:-1])
    assert all(math.isnan(x) for x in bootstrap_mean_ci([math.nan]))


# --- a synthetic log with known answers -------------------------------------------------------------------------

FLOOR_Z = 0.05  # resting height of the synthetic drone [m]
CENTER = np.array([0.3, -0.2])  # circle centre [m]
RADIUS, OMEGA = 0.5, 1.0  # circle radius [m] and rate [rad/s]: 0.5 m/s
TRACK_DELAY, EST_DELAY = 0.03, 0.02  # Vicon trails the setpoint; the estimate trails Vicon [s]
T_TAKEOFF, T_DESCENT, T_END = 2.0, 14.0, 20.0
DESCENT_RATE = 0.4  # setpoint sink rate [m/s]
T_FREEZE = T_DESCENT + 0.5 / DESCENT_RATE  # setpoint z crosses 0.5 m: the x/y setpoint is held from here
T_CONTACT = T_DESCENT + (1.0 - FLOOR_Z) / DESCENT_RATE + TRACK_DELAY  # Vicon reaches the floor
T_MOTORS_OFF = T_CONTACT + 0.3
LANDING_OFFSET = np.array([0.02, 0.0])  # Vicon x/y - held setpoint at touchdown [m]
SLIDE = np.array([0.01, 0.0])  # slide after the motors stop [m]
BOUNCE_TOP = FLOOR_Z + 0.02  # top of the bounce after contact [m]


def _smoothstep(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def _circle(t: np.ndarray) -> np.ndarray:
    a = OMEGA * (t - T_TAKEOFF)
    return CENTER + RADIUS * np.stack([np.cos(a), np.sin(a)], axis=-1)


HELD = _circle(np.array(T_FREEZE))


def _setpoint(t: np.ndarray) -> np.ndarray:
    """Setpoint x, y, z [m]: a circle from take-off, a climb to 1 m, a descent, then held x/y."""
    xy = np.where((t < T_FREEZE)[:, None], _circle(t), HELD)
    climb = FLOOR_Z + (1.0 - FLOOR_Z) * _smoothstep((t - T_TAKEOFF) / 2.0)
    z = np.where(t < T_DESCENT, climb, np.maximum(0.0, 1.0 - DESCENT_RATE * (t - T_DESCENT)))
    return np.column_stack([xy, z])


def _vicon(t: np.ndarray) -> np.ndarray:
    """Vicon x, y, z [m]: the setpoint 30 ms late, then a landing 2 cm off the held setpoint, a bounce and a slide."""
    p = _setpoint(t - TRACK_DELAY)
    p[:, 2] = np.maximum(p[:, 2], FLOOR_Z)
    p[t < T_TAKEOFF + TRACK_DELAY, :2] = _circle(np.array(T_TAKEOFF))
    landing = t > T_FREEZE + TRACK_DELAY
    blend = _smoothstep((t - (T_FREEZE + 0.05)) / 0.7)[:, None] * LANDING_OFFSET
    slide = _smoothstep((t - (T_MOTORS_OFF + 0.2)) / 0.5)[:, None] * SLIDE
    p[landing, :2] = (HELD + blend + slide)[landing]
    hop = (t > T_CONTACT + 0.1) & (t < T_CONTACT + 0.4)
    p[hop, 2] = FLOOR_Z + (BOUNCE_TOP - FLOOR_Z) * np.sin(np.pi * (t[hop] - T_CONTACT - 0.1) / 0.3)
    return p


def synthetic_log(noise_m: float = 0.0, seed: int = 1) -> pd.DataFrame:
    """A clean 100 Hz flight in the NanoBench layout with known delays, landing offset, slide and battery."""
    t = np.round(np.arange(0.0, T_END, 0.01), 6)
    sp = _setpoint(t)
    p = _vicon(t)
    est = _vicon(t - EST_DELAY)
    if noise_m:
        p[:, :2] += np.random.default_rng(seed).normal(0.0, noise_m, size=(len(t), 2))
    v = np.gradient(p, t, axis=0)
    motors_on = (t >= T_TAKEOFF) & (t < T_MOTORS_OFF)
    cols: dict[str, np.ndarray] = {"t": t + 1000.0}  # read as-is: flight_metrics must not need t to start at 0
    cols.update(px=p[:, 0], py=p[:, 1], pz=p[:, 2], qx=0 * t, qy=0 * t, qz=0 * t, qw=1 + 0 * t)
    cols.update(vx=v[:, 0], vy=v[:, 1], vz=v[:, 2])
    for axis in "xyz":
        cols[f"imu_acc_{axis}"] = (1.0 if axis == "z" else 0.0) + 0 * t
        cols[f"imu_gyro_{axis}"] = 0 * t
    for c in MOTOR_COLUMNS:
        cols[c] = np.where(motors_on, 40000.0, 0.0)
    est_v = np.gradient(est, t, axis=0)
    for k, c in enumerate(ESTIMATE_COLUMNS):
        cols[c] = est[:, k] if k < 3 else est_v[:, k - 3]
    zero_sp = ~motors_on | (t >= T_MOTORS_OFF - 0.01)  # the last motors-on sample already has the 0, 0, 0 setpoint
    cols["sp_ctrltarget_x"] = np.where(zero_sp, 0.0, sp[:, 0])
    cols["sp_ctrltarget_y"] = np.where(zero_sp, 0.0, sp[:, 1])
    cols["sp_ctrltarget_z"] = np.where(zero_sp, 0.0, sp[:, 2])
    cols["sp_ctrltarget_yaw"] = 0 * t
    flight_v = 3.7 - 0.2 * (t - T_TAKEOFF) / (T_MOTORS_OFF - T_TAKEOFF)
    cols["pwr_pm_vbat"] = np.where(t < T_TAKEOFF, 4.1, np.where(motors_on, flight_v, 3.9))
    return pd.DataFrame(cols)


@pytest.fixture(scope="module")
def synthetic() -> tuple[pd.DataFrame, FlightMetrics]:
    df = synthetic_log()
    return df, flight_metrics(df, "synthetic")


def test_synthetic_tracking_error_is_the_30_ms_delay(synthetic):
    _, m = synthetic
    chord = 2.0 * RADIUS * math.sin(OMEGA * TRACK_DELAY / 2.0)  # |circle(t) - circle(t - 30 ms)|
    assert m.track_xy_mean_m == pytest.approx(chord, rel=0.02)
    assert m.track_xy_p90_m == pytest.approx(chord, rel=0.02)
    # per axis: chord * |sin|, whose mean over whole turns is 2/pi of the chord
    assert m.track_x_mean_m == pytest.approx(2.0 / math.pi * chord, rel=0.1)
    assert m.track_y_mean_m == pytest.approx(2.0 / math.pi * chord, rel=0.1)
    assert m.track_z_mean_m < 0.005  # only the climb and the descent are off, by their speed times 30 ms
    assert m.track_z_p90_m == pytest.approx(DESCENT_RATE * TRACK_DELAY, abs=5e-4)
    assert m.track_speed_mean_mps == pytest.approx(RADIUS * OMEGA, rel=0.02)
    assert m.track_start_s == pytest.approx(T_TAKEOFF + 1.0, abs=0.05)  # setpoint z reaches 0.5 m
    assert m.track_end_s == pytest.approx(T_FREEZE, abs=0.02)
    assert not m.did_not_climb and math.isnan(m.onboard_lost_s)
    assert m.n_samples == 2000 and m.duration_s == pytest.approx(T_END - 0.01)


def test_synthetic_estimate_lag_and_error_are_the_20_ms_delay(synthetic):
    _, m = synthetic
    assert m.est_lag_s == pytest.approx(EST_DELAY, abs=0.002)
    assert m.est_xy_mean_m == pytest.approx(RADIUS * OMEGA * EST_DELAY, rel=0.05)


def test_synthetic_landing_offsets_slide_and_bounce(synthetic):
    df, m = synthetic
    assert (m.landing_sp_x_m, m.landing_sp_y_m) == pytest.approx(tuple(HELD), abs=1e-9)
    assert m.touchdown_offset_m == pytest.approx(0.02, abs=1e-4)
    assert m.rest_offset_m == pytest.approx(0.03, abs=1e-4)
    assert m.slide_m == pytest.approx(0.01, abs=1e-4)
    assert T_CONTACT - 0.05 < m.touchdown_s <= T_CONTACT
    z_td = float(np.interp(m.touchdown_s, df["t"] - df["t"].iloc[0], df["pz"]))
    assert FLOOR_Z < z_td <= FLOOR_Z + 0.01
    assert m.bounce_m == pytest.approx(BOUNCE_TOP - z_td, abs=2e-4)
    assert m.touchdown_vz_mps == pytest.approx(-DESCENT_RATE, abs=0.02)


def test_a_setpoint_still_moving_low_in_the_descent_does_not_pull_the_held_point_along():
    """A helix winding down: the x/y setpoint keeps moving below half height, and is held only from 0.15 m."""
    df = synthetic_log()
    t = df["t"].to_numpy() - 1000.0
    t_hold = T_DESCENT + 0.85 / DESCENT_RATE  # setpoint z crosses 0.15 m
    held = _circle(np.array(t_hold))
    moving = (t >= T_FREEZE) & (t < t_hold)
    holding = (t >= t_hold) & (t < T_MOTORS_OFF - 0.01)  # then the firmware's 0, 0, 0
    assert holding.sum() * 0.01 > HELD_WINDOW_S and moving.sum() > holding.sum()  # mostly moving
    df.loc[moving, ["sp_ctrltarget_x", "sp_ctrltarget_y"]] = _circle(t[moving])
    df.loc[holding, ["sp_ctrltarget_x", "sp_ctrltarget_y"]] = held
    m = flight_metrics(df, "helix")
    assert (m.landing_sp_x_m, m.landing_sp_y_m) == pytest.approx(tuple(held), abs=1e-9)


def test_synthetic_battery(synthetic):
    _, m = synthetic
    assert m.vbat_start_v == pytest.approx(4.1)
    assert m.vbat_flight_min_v == pytest.approx(3.5, abs=0.005)
    assert m.vbat_flight_median_v == pytest.approx(3.6, abs=0.005)
    assert m.vbat_end_v == pytest.approx(3.9)


def test_jitter_is_the_noise_above_1_hz():
    clean = flight_metrics(synthetic_log(), "clean")
    assert clean.jitter_xy_m < 0.0005  # a 0.16 Hz circle barely leaks through the 1 Hz high-pass
    noisy = flight_metrics(synthetic_log(noise_m=0.002), "noisy")
    # white noise of 2 mm rms at 100 Hz: 49 of its 50 Hz lie above the corner
    assert noisy.jitter_x_m == pytest.approx(0.002, rel=0.1)
    assert noisy.jitter_y_m == pytest.approx(0.002, rel=0.1)
    assert noisy.jitter_xy_m == pytest.approx(math.sqrt(0.5 * (noisy.jitter_x_m**2 + noisy.jitter_y_m**2)))
    assert noisy.est_lag_s == pytest.approx(EST_DELAY, abs=0.005)


def test_a_lost_onboard_log_is_cut_off_and_leaves_the_landing_unmeasured():
    df = synthetic_log()
    t = df["t"].to_numpy() - df["t"].iloc[0]
    cut = int(np.searchsorted(t, 10.0))
    onboard = [*MOTOR_COLUMNS, *ESTIMATE_COLUMNS, "imu_acc_x", "imu_acc_y", "imu_acc_z", "pwr_pm_vbat"]
    onboard += ["sp_ctrltarget_x", "sp_ctrltarget_y", "sp_ctrltarget_z", "sp_ctrltarget_yaw"]
    for c in onboard:  # what the dataset does when the radio log stops: a straight line through the last two samples
        y = df[c].to_numpy().copy()
        slope = (y[cut - 1] - y[cut - 2]) / (t[cut - 1] - t[cut - 2])
        y[cut:] = y[cut - 1] + slope * (t[cut:] - t[cut - 1])
        df[c] = y
    m = flight_metrics(df, "lost")
    assert m.onboard_lost_s == pytest.approx(t[cut], abs=0.011)
    assert m.track_end_s < 10.0
    assert m.track_xy_mean_m == pytest.approx(2.0 * RADIUS * math.sin(OMEGA * TRACK_DELAY / 2.0), rel=0.02)
    assert math.isnan(m.touchdown_offset_m) and math.isnan(m.rest_offset_m) and math.isnan(m.vbat_end_v)


def test_read_flight_shifts_time_to_zero_and_round_trips_a_csv(tmp_path):
    path = tmp_path / "sim.csv"
    synthetic_log().to_csv(path, index=False)
    df = read_flight(path)
    assert df["t"].iloc[0] == 0.0 and df["t"].iloc[-1] == pytest.approx(T_END - 0.01)
    m = flight_metrics(df, "sim")
    assert m.touchdown_offset_m == pytest.approx(0.02, abs=1e-4)


# --- bad input ------------------------------------------------------------------------------------------------


def _raises_naming(path: Path) -> pytest.ExceptionInfo[BadInputError]:
    with pytest.raises(BadInputError) as info:
        read_flight(path)
    message = str(info.value)
    assert str(path) in message and "\n" not in message
    assert info.value.exit_code == ExitCode.BAD_INPUT
    return info


def _small_csv(tmp_path: Path, name: str) -> tuple[pd.DataFrame, Path]:
    return synthetic_log().iloc[:400].copy(), tmp_path / name


def test_a_missing_file_is_bad_input(tmp_path):
    assert "no such file" in str(_raises_naming(tmp_path / "absent.csv.gz").value)


def test_a_truncated_gzip_is_bad_input(tmp_path):
    raw = (DATA / f"{CIRCLE}.csv.gz").read_bytes()
    path = tmp_path / "truncated.csv.gz"
    path.write_bytes(raw[: len(raw) // 3])
    assert "cannot read" in str(_raises_naming(path).value)


def test_a_gzip_with_corrupt_deflate_data_is_bad_input(tmp_path):
    raw = bytearray((DATA / f"{CIRCLE}.csv.gz").read_bytes())
    raw[2000:2100] = bytes(b ^ 0x55 for b in raw[2000:2100])  # zlib.error, not an OSError, from inside the stream
    path = tmp_path / "corrupt.csv.gz"
    path.write_bytes(bytes(raw))
    assert "cannot read" in str(_raises_naming(path).value)


def test_a_file_that_is_not_gzip_is_bad_input(tmp_path):
    path = tmp_path / "plain.csv.gz"
    path.write_text("t,px\n0,1\n")
    _raises_naming(path)


def test_a_missing_column_is_bad_input(tmp_path):
    df, path = _small_csv(tmp_path, "nocol.csv")
    df.drop(columns=["est_stateEstimate_y"]).to_csv(path, index=False)
    assert "est_stateEstimate_y" in str(_raises_naming(path).value)


def test_a_non_numeric_cell_is_bad_input(tmp_path):
    df, path = _small_csv(tmp_path, "text.csv.gz")
    df = df.astype({"pz": object})
    df.loc[123, "pz"] = "high"
    with gzip.open(path, "wt") as fh:
        df.to_csv(fh, index=False)
    message = str(_raises_naming(path).value)
    assert "pz" in message and "'high'" in message and "row 123" in message


def test_a_few_lost_samples_are_interpolated_and_a_longer_hole_is_bad_input(tmp_path):
    """A mocap drops a frame now and then; up to 0.1 s of missing samples is filled in time, more is refused."""
    df, path = _small_csv(tmp_path, "hole.csv")
    df.loc[50:52, "px"] = np.nan  # 3 samples at 100 Hz
    df.loc[0, "qw"] = np.nan  # at the start: the nearest reading
    df.to_csv(path, index=False)
    got = read_flight(path)
    t = got["t"].to_numpy()
    want = np.interp(t[50:53], t[[49, 53]], df["px"].to_numpy()[[49, 53]])
    np.testing.assert_allclose(got["px"].to_numpy()[50:53], want)
    assert got["qw"].iloc[0] == df["qw"].iloc[1]
    df.loc[100:130, "py"] = np.nan  # 0.3 s
    df.to_csv(path, index=False)
    message = str(_raises_naming(path).value)
    assert "column py has 31 missing values from row 100" in message and "0.1 s" in message
    df.loc[100:130, "py"] = np.inf
    df.to_csv(path, index=False)
    assert "column py has an infinite value at row 100" in str(_raises_naming(path).value)


@pytest.mark.parametrize(("column", "value", "needle"), [
    ("qw", 0.0, "no rotation"),  # with qx = qy = qz = 0: the zero quaternion
    ("qw", 1e300, "no rotation"),
    ("vx", 1e300, "column vx reads"),
    ("imu_acc_z", 1e308, "column imu_acc_z reads"),
    ("sp_ctrltarget_x", 1e300, "column sp_ctrltarget_x reads"),
])  # fmt: skip
def test_values_no_flight_has_are_bad_input_naming_the_column_and_row(tmp_path, column, value, needle):
    df, path = _small_csv(tmp_path, "odd.csv")
    if column == "qw" and value == 0.0:
        df.loc[77, ["qx", "qy", "qz"]] = 0.0
    df.loc[77, column] = value
    df.to_csv(path, index=False)
    message = str(_raises_naming(path).value)
    assert needle in message and "row 77" in message


def test_a_column_named_twice_and_a_clock_jump_are_bad_input(tmp_path):
    df, path = _small_csv(tmp_path, "twice.csv")
    df.insert(3, "t2", df["t"] + 5.0)
    df.rename(columns={"t2": "t"}).to_csv(path, index=False)
    assert "column t appears twice" in str(_raises_naming(path).value)
    df, path = _small_csv(tmp_path, "jump.csv")
    df.loc[200:, "t"] += 1e6
    df.to_csv(path, index=False)
    assert "t jumps by 1e+06 s at row 200" in str(_raises_naming(path).value)


def test_battery_rows_before_the_first_reading_and_gaps_hold_the_nearest_reading(tmp_path):
    """The power monitor samples at 10 Hz: rows before its first sample are empty or 0 V, as NanoBench's loader
    assumes; they take the first reading, a later gap the last one. No reading at all is bad input."""
    df, path = _small_csv(tmp_path, "vbat.csv")
    first, gap = float(df.loc[5, "pwr_pm_vbat"]), float(df.loc[59, "pwr_pm_vbat"])
    df.loc[:2, "pwr_pm_vbat"] = np.nan
    df.loc[3:4, "pwr_pm_vbat"] = 0.0
    df.loc[60:62, "pwr_pm_vbat"] = np.nan
    df.to_csv(path, index=False)
    v = read_flight(path)["pwr_pm_vbat"].to_numpy()
    assert (v[:5] == df.loc[5, "pwr_pm_vbat"]).all() and v[5] == first and (v[60:63] == gap).all()
    df["pwr_pm_vbat"] = 0.0
    df.to_csv(path, index=False)
    assert "pwr_pm_vbat has no battery reading" in str(_raises_naming(path).value)


def test_too_few_rows_and_time_going_back_are_bad_input(tmp_path):
    df, path = _small_csv(tmp_path, "short.csv")
    df.iloc[:150].to_csv(path, index=False)
    assert "150 rows" in str(_raises_naming(path).value)
    df.loc[300, "t"] = df.loc[299, "t"]
    path = tmp_path / "stuck.csv"
    df.to_csv(path, index=False)
    assert "row 300" in str(_raises_naming(path).value)


def test_time_not_in_seconds_and_positions_not_in_metres_are_bad_input(tmp_path):
    df, path = _small_csv(tmp_path, "ms.csv")
    df.assign(t=df["t"] * 1000.0).to_csv(path, index=False)  # t in milliseconds
    assert "t must be in seconds" in str(_raises_naming(path).value)
    path = tmp_path / "mm.csv"
    df.assign(pz=df["pz"] * 1000.0).to_csv(path, index=False)  # the mocap in millimetres
    message = str(_raises_naming(path).value)
    assert "column pz" in message and "metres" in message


def test_a_log_at_another_rate_is_resampled_to_the_replays_rate_and_measures_the_same(synthetic):
    df, m = synthetic
    assert fl.on_uniform_grid(df, 0.01) is df  # at the rate already: as it is
    half = df.iloc[::2].copy()  # 50 Hz
    half["t"] -= half["t"].iloc[0]
    half.loc[half.index[1::2], ["qx", "qy", "qz", "qw"]] *= -1.0  # q and -q on alternate rows: one attitude
    again = fl.on_uniform_grid(half, 0.01, "half")
    assert list(again.columns) == list(COLUMNS)
    assert np.allclose(np.diff(again["t"]), 0.01) and len(again) == pytest.approx(len(df), abs=2)
    assert np.allclose(np.abs(again["qw"]), 1.0)  # not a blend of q and -q through zero
    m2 = flight_metrics(again, "half")
    assert m2.takeoff_s == pytest.approx(m.takeoff_s, abs=0.02)
    assert m2.touchdown_offset_m == pytest.approx(m.touchdown_offset_m, abs=0.002)
    assert m2.track_xy_mean_m == pytest.approx(m.track_xy_mean_m, rel=0.05)
    with pytest.raises(BadInputError, match="short: 21 rows at 100 Hz"):
        fl.on_uniform_grid(half.iloc[:3].assign(t=[0.0, 0.1, 0.2]), 0.01, "short")


def test_an_empty_file_and_a_wrong_suffix_are_bad_input(tmp_path):
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    _raises_naming(empty)
    other = tmp_path / "flight.parquet"
    other.write_text("x")
    _raises_naming(other)


def test_flight_metrics_refuses_a_frame_without_the_columns_or_a_flight():
    df = synthetic_log()
    with pytest.raises(BadInputError, match="sim-7: missing column"):
        flight_metrics(df.drop(columns=["pz"]), "sim-7")
    grounded = df.copy()
    for c in MOTOR_COLUMNS:
        grounded[c] = 0.0
    with pytest.raises(BadInputError, match="grounded: the motors never run"):
        flight_metrics(grounded, "grounded")


def test_a_log_longer_than_any_flight_is_refused_without_reading_it_all(tmp_path, monkeypatch):
    src = fl.read_flight(DATA / "B2_circle_slow_rep1.csv.gz")
    path = tmp_path / "long.csv"
    src.to_csv(path, index=False)
    monkeypatch.setattr(fl, "MAX_ROWS", 300)
    with pytest.raises(BadInputError, match="long.csv: more than 300 rows"):
        fl.read_flight(path)
