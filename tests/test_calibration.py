"""Replaying real flights in the world, comparing them, fitting the realism, and `tornado calibrate`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from tornadodrone.calibration import fit as calib
from tornadodrone.calibration import flightlog as fl
from tornadodrone.calibration import replay as rp
from tornadodrone.cli import app
from tornadodrone.profiles import RealismConfig, expand_realism

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("calibration")]

DATA = Path(__file__).parent / "data" / "nanobench"
CIRCLE = DATA / "B2_circle_slow_rep1.csv.gz"
FIGURE8 = DATA / "B3_figure8_medium_rep1.csv.gz"
RAMP = DATA / "B6_linear_ramp_rep1.csv.gz"  # the drone never climbed: left out of replays


def _realism(name: str, **fields) -> RealismConfig:
    return RealismConfig.model_validate({**expand_realism(name), **fields})


@pytest.fixture(scope="module")
def flights() -> list[calib.Flight]:
    return calib.load_flights([CIRCLE, FIGURE8])


def test_a_replay_follows_the_logged_flight_and_lands_where_it_did(flights):
    sim = rp.replay([f.log for f in flights], _realism("ideal"))
    for f, s in zip(flights, sim, strict=True):
        real, m = f.metrics, fl.flight_metrics(s)
        assert len(s) == len(f.log) - rp.find_start(f.log).k0
        assert m.track_xy_mean_m == pytest.approx(real.track_xy_mean_m, rel=0.3)  # the same setpoints, the same PID
        land = np.array([real.landing_sp_x_m, real.landing_sp_y_m])
        assert np.array([m.landing_sp_x_m, m.landing_sp_y_m]) == pytest.approx(land, abs=1e-6)
        assert m.touchdown_offset_m < 0.01  # the ideal drone lands on its setpoint ...
        assert np.isnan(s["pwr_pm_vbat"]).sum() == 0
    assert calib.compare(flights, _realism("ideal"), repeats=1).table.set_index("field").loc[
        "est_lag_s", "sim"] == pytest.approx(0.0, abs=1e-3)  # ... and flies on the truth  # fmt: skip


def test_the_calibrated_world_is_as_imprecise_as_the_flights(flights):
    c = calib.compare(flights, _realism("calibrated"), repeats=3)
    t = c.table.set_index("field")
    assert 5.0 < t.loc["est_lag_s", "sim"] < 40.0  # [ms] the estimate trails Vicon
    assert t.loc["touchdown_offset_m", "sim"] > 0.3  # [cm] centimetres, not millimetres
    assert 3.0 < t.loc["vbat_flight_median_v", "sim"] < 4.0  # the battery sags in flight
    assert set(c.flights["source"]) == {"real", "sim"} and len(c.flights) == 2 + 2 * 3


def test_payload_is_measured_from_the_hover_command(flights):
    payload = calib.measure_payload(flights, _realism("ideal"))
    assert 0.005 < payload < 0.025  # the flights' drone carries markers and decks
    sag, discharge = calib.measure_battery(flights)
    assert 0.2 < sag < 1.5 and 0.0 <= discharge < 0.05


def test_the_fit_picks_the_setting_closest_to_the_flights(flights):
    grid = {"force_noise_n": (0.0, 0.006), "mocap_latency_s": (0.0, 0.012)}
    result = calib.fit(flights, _realism("ideal"), repeats=1, passes=1, grid=grid)
    assert result.realism.name == "calibrated" and result.realism.onboard_estimator
    assert len(result.history) == 3  # the second term's first value is the setting already scored
    best = result.history.sort_values("loss").iloc[0]
    assert result.realism.mocap_latency_s == best["mocap_latency_s"]
    assert result.realism.mocap_latency_s == 0.012  # a lagging estimate is what the flights show
    assert result.realism.motor_cut_delay_s == pytest.approx(0.012 + calib.FLIGHT_PERIOD_S)
    assert result.comparison.realism == result.realism  # what run.json records is what the fit wrote
    again = calib.fit(flights, _realism("ideal"), repeats=1, passes=1, grid=grid)
    assert again.history["loss"].tolist() == result.history["loss"].tolist()  # seeded: the same fit


def test_a_flight_that_never_climbed_is_left_out():
    assert [f.name for f in calib.load_flights([DATA])] == ["B2_circle_slow_rep1", "B3_figure8_medium_rep1"]


def _invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def test_calibrate_writes_the_comparison_and_a_loadable_fitted_realism(tmp_path, monkeypatch):
    monkeypatch.setattr(calib, "SEARCH_GRID", {"force_noise_n": (0.0, 0.004)})
    out = tmp_path / "cal"
    r = _invoke("calibrate", CIRCLE, "--fit", "--repeats", "1", "--out", out)
    assert r.exit_code == 0, r.output
    assert "touchdown offset" in r.output and "estimate lag" in r.output
    for name in ("run.json", "comparison.csv", "comparison.md", "flights.csv", "overlay.png", "realism.yaml"):
        assert (out / name).stat().st_size > 0, name
    run = json.loads((out / "run.json").read_text())
    assert run["fit"] and run["realism"]["name"] == "calibrated" and run["seed"] == 0
    fields = yaml.safe_load((out / "realism.yaml").read_text())
    assert RealismConfig.model_validate(fields).force_noise_n in (0.0, 0.004)
    # The fitted file is a realism `calibrate` (and a profile) can use.
    again = _invoke("calibrate", CIRCLE, "--realism", out / "realism.yaml", "--repeats", "1", "--out", tmp_path / "b")
    assert again.exit_code == 0, again.output
    assert _invoke("calibrate", CIRCLE, "--out", out).exit_code == 2  # not into a used folder without --force
    rep = _invoke("report", out, "--out", tmp_path / "rep")  # a calibration is not a run report reads: it says so
    assert rep.exit_code == 2 and "a calibrate folder (its tables are comparison.md" in rep.output, rep.output


@pytest.mark.parametrize(
    "args, says",
    [
        (["nope.csv"], "nope.csv"),
        ([DATA / "LICENSE"], "LICENSE"),
        ([CIRCLE, "--realism", "gritty"], "no such realism"),
        ([CIRCLE, "--repeats", "0"], "--repeats"),
        ([RAMP], "no flight that climbed"),
    ],
)
def test_calibrate_refuses_bad_input_in_one_line(tmp_path, args, says):
    r = _invoke("calibrate", *args, "--out", tmp_path / "o")
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.exit_code == 2 and len(lines) == 1 and says in lines[0], r.output
    assert not (tmp_path / "o").exists()  # refused before an output folder was made


def test_calibrate_refuses_a_battery_that_is_not_in_volts(tmp_path):
    log = fl.read_flight(CIRCLE)
    path = tmp_path / "millivolts.csv"
    log.assign(pwr_pm_vbat=log["pwr_pm_vbat"] * 1000.0).to_csv(path, index=False)
    r = _invoke("calibrate", path, "--out", tmp_path / "o")
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.exit_code == 2 and len(lines) == 1 and "pwr_pm_vbat" in lines[0] and "volts" in lines[0], r.output
    assert "Traceback" not in r.output and "RuntimeWarning" not in r.output


def test_a_flight_logged_at_50_hz_loads_at_the_replays_rate(tmp_path, flights):
    log = fl.read_flight(CIRCLE)
    path = tmp_path / "circle_50hz.csv"
    log.iloc[::2].to_csv(path, index=False)
    (half,) = calib.load_flights([path])
    assert np.allclose(np.diff(half.log["t"]), 1.0 / rp.LOG_HZ)
    full = flights[0].metrics
    assert half.metrics.takeoff_s == pytest.approx(full.takeoff_s, abs=0.03)
    assert half.metrics.touchdown_offset_m == pytest.approx(full.touchdown_offset_m, abs=0.005)
    assert half.metrics.duration_s == pytest.approx(full.duration_s, abs=0.03)


def test_our_estimator_on_a_flights_own_sensors_lags_as_the_logged_estimate(flights):
    from tornadodrone.calibration.estimator import estimator_check, replay_estimator

    still = estimator_check(flights, 0.0)
    late = estimator_check(flights, 0.016)
    assert (late["ours_lag_ms"] > still["ours_lag_ms"] + 10).all()  # the mocap latency shows as lag, ms for ms
    assert (late["ours_vs_logged_xy_mm"] < 40).all()  # within centimetres of what the drone computed
    ours = replay_estimator(flights[0].log, 0.016)
    assert np.isfinite(ours[[c for c in ours.columns if c.startswith("est_")]].to_numpy()).all()


def test_a_log_that_starts_in_the_air_replays_from_its_first_row(flights):
    log = flights[0].log
    start = rp.find_start(log)
    airborne = log.iloc[start.k0 + 100 :].reset_index(drop=True)  # as `tornado fly` logs: from the agent's take-over
    s = rp.find_start(airborne)
    assert s.k0 == 0 and s.rest_z_m == pytest.approx(start.rest_z_m, abs=0.01)  # it rests where it landed
    grounded = log.copy()
    grounded[list(fl.MOTOR_COLUMNS)] = 0.0
    with pytest.raises(ValueError, match="never took off"):
        rp.find_start(grounded)


def test_a_flight_flown_at_another_heading_replays_at_that_heading(flights):
    """The same circle turned 90 degrees about z: the replayed drone holds the heading it starts with."""
    from scipy.spatial.transform import Rotation

    log = flights[0].log.copy()
    est = "est_stateEstimate_"
    pairs = [("px", "py"), ("vx", "vy"), ("sp_ctrltarget_x", "sp_ctrltarget_y"), (est + "x", est + "y"),
             (est + "vx", est + "vy")]  # fmt: skip
    for a, b in pairs:
        x, y = log[a].to_numpy().copy(), log[b].to_numpy().copy()
        log[a], log[b] = -y, x
    quat = ["qx", "qy", "qz", "qw"]
    log[quat] = (Rotation.from_euler("z", 90.0, degrees=True) * Rotation.from_quat(log[quat].to_numpy())).as_quat()
    base, turned = rp.replay([flights[0].log, log], _realism("ideal"))
    yaw_deg = Rotation.from_quat(turned[quat].to_numpy()).as_euler("ZYX", degrees=True)[:, 0]
    assert np.abs(yaw_deg - 90.0).max() < 5.0
    m0, m1 = fl.flight_metrics(base), fl.flight_metrics(turned)
    assert m1.track_xy_mean_m == pytest.approx(m0.track_xy_mean_m, rel=0.05)
