"""Real flights against their replays, and the realism fitted to make them agree.

:func:`compare` replays flights (:mod:`~tornadodrone.calibration.replay`) and measures real and
simulated logs alike (:mod:`~tornadodrone.calibration.flightlog`), paired flight by flight.

:func:`fit` builds a realism from flights in two steps:

1. **Measured** terms, read off the logs directly:

   * ``payload_kg``: the mass the real motors carry. The mean motor command while tracking
     scales with the weight the thrust holds up, so the payload is the bare airframe's mass
     times the ratio of the real command to the command of a replay without payload, minus one.
   * ``battery_sag_v`` and ``battery_discharge_vps``: least squares of the logged voltage in
     flight against the hover load and the load-time used, from each flight's start voltage
     (:func:`~tornadodrone.env.onboard.battery_voltage`).

2. **Searched** terms, each matched to the figure it drives, by coordinate descent over a grid
   (two passes; the loss is the sum of squared log-ratios simulated / real of the medians over
   flights of :data:`FIT_TARGETS`):

   * ``mocap_latency_s`` -> the estimate's lag behind Vicon;
   * ``force_noise_n`` -> jitter above 1 Hz;
   * ``thrust_tilt_deg`` -> the touchdown offset from the held setpoint;
   * ``restitution`` -> the offset at rest.

Set, not fitted (:data:`FIXED`): the onboard estimator is on, and the accelerometer carries the
noise the firmware's filter assumes of it (``procNoiseAcc_xy``). Derived: ``motor_cut_delay_s`` is
the fitted mocap latency plus one period of the 100 Hz flight loop, which cuts the motors once
mocap shows the drone on the pad (``link/flight.py``); the replays themselves cut the motors when
the logged ones stopped. Everything else keeps the value
of the realism the fit starts from (the estimator's gains are the firmware's; see
:mod:`tornadodrone.env.onboard`). The search is seeded, so a fit is re-run to the same numbers.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from tornadodrone.calibration import flightlog as fl
from tornadodrone.calibration import replay as rp
from tornadodrone.env import crazyflie as cf
from tornadodrone.env import onboard
from tornadodrone.errors import BadInputError
from tornadodrone.profiles import MAX_CELL_V, RealismConfig

# (FlightMetrics field, what it is, unit scale for printing, unit)
FIGURES: tuple[tuple[str, str, float, str], ...] = (
    ("track_xy_mean_m", "tracking error xy, mean", 100.0, "cm"),
    ("track_xy_p90_m", "tracking error xy, p90", 100.0, "cm"),
    ("track_z_mean_m", "tracking error z, mean", 100.0, "cm"),
    ("track_z_p90_m", "tracking error z, p90", 100.0, "cm"),
    ("jitter_xy_m", "jitter above 1 Hz, xy", 1000.0, "mm"),
    ("est_xy_mean_m", "estimate - Vicon xy, mean", 1000.0, "mm"),
    ("est_lag_s", "estimate lag behind Vicon", 1000.0, "ms"),
    ("vbat_flight_median_v", "battery in flight, median", 1.0, "V"),
    ("vbat_flight_min_v", "battery in flight, min", 1.0, "V"),
    ("vbat_end_v", "battery after landing", 1.0, "V"),
    ("touchdown_offset_m", "touchdown offset", 100.0, "cm"),
    ("rest_offset_m", "rest offset", 100.0, "cm"),
    ("slide_m", "slide after touchdown", 100.0, "cm"),
    ("bounce_m", "bounce", 100.0, "cm"),
)
FLIGHT_PERIOD_S = 0.01  # the flight loop's period (100 Hz)
FIXED = {"onboard_estimator": True, "acc_noise_mps2": onboard.PROC_NOISE_ACC_XY}
FIT_TARGETS = ("est_lag_s", "jitter_xy_m", "touchdown_offset_m", "rest_offset_m")
SEARCH_GRID: dict[str, tuple[float, ...]] = {
    "mocap_latency_s": (0.0, 0.004, 0.008, 0.012, 0.016, 0.02),
    "force_noise_n": (0.0, 0.002, 0.004, 0.006, 0.008, 0.01),
    "thrust_tilt_deg": (0.0, 0.5, 1.0, 1.5, 2.0, 3.0),
    "restitution": (0.0, 0.2, 0.4, 0.5, 0.6, 0.7),
}


@dataclass
class Flight:
    """A real flight, ready to replay: its name and its log up to where the onboard log was lost."""

    name: str
    log: pd.DataFrame
    metrics: fl.FlightMetrics


def load_flights(paths: Sequence[Path]) -> list[Flight]:
    """Flights from files and folders (every ``*.csv`` and ``*.csv.gz`` inside); refuses none found.

    A flight whose drone never climbed cannot be replayed against its setpoints and is left out;
    a flight whose onboard log was lost is cut where it was lost. A log at another rate than the
    replay's :data:`~tornadodrone.calibration.replay.LOG_HZ` is resampled to it
    (:func:`~tornadodrone.calibration.flightlog.on_uniform_grid`); one whose battery before take-off
    is not a voltage is refused.
    """
    files: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(q for q in p.iterdir() if q.name.endswith((".csv", ".csv.gz")))
            if not found:
                raise BadInputError(f"{p}: no .csv or .csv.gz flight logs in this folder")
            files += found
        else:
            files.append(p)
    flights = []
    for f in files:
        log = fl.on_uniform_grid(fl.read_flight(f), 1.0 / rp.LOG_HZ, str(f))
        try:
            start = rp.find_start(log)
        except ValueError as exc:
            raise BadInputError(f"{f}: {exc}") from None
        before = log["pwr_pm_vbat"].to_numpy()[: max(1, start.k0)]  # the replay's battery starts from these
        off = np.flatnonzero((before < 0.0) | (before > MAX_CELL_V))
        if len(off):
            raise BadInputError(f"{f}: pwr_pm_vbat reads {before[off[0]]:.4g} at row {off[0]}, before take-off; "
                                f"the battery is in volts (a one-cell LiPo, at most {MAX_CELL_V} V)")  # fmt: skip
        m = fl.flight_metrics(log, f.name)
        if m.did_not_climb:
            continue
        if math.isfinite(m.onboard_lost_s):
            log = log[log["t"] < m.onboard_lost_s].reset_index(drop=True)
        flights.append(Flight(f.name.split(".csv")[0], log, m))
    if not flights:
        raise BadInputError(f"{', '.join(map(str, paths))}: no flight that climbed to its setpoints")
    return flights


@dataclass
class Comparison:
    """Real and simulated figures, flight by flight and summarised."""

    realism: RealismConfig
    flights: pd.DataFrame  # one row per (flight, source): every FlightMetrics field
    table: pd.DataFrame  # one row per figure: real and sim medians, their ratio, the real 95 % interval
    sims: list[pd.DataFrame]  # the simulated logs, flight-major (repeats per flight)


def _median_paired(real: pd.DataFrame, sim: pd.DataFrame, field: str) -> tuple[float, float]:
    """Medians over flights of a figure, over the flights where the real one could be measured."""
    r = real[field].to_numpy(dtype=float)
    s = sim.groupby("flight")[field].median().reindex(real.index).to_numpy(dtype=float)
    ok = np.isfinite(r) & np.isfinite(s)
    if not ok.any():
        return math.nan, math.nan
    return float(np.median(r[ok])), float(np.median(s[ok]))


def compare(
    flights: list[Flight], realism: RealismConfig, *, repeats: int = 4, seed: int = 0, motor_tau_s: float | None = None
) -> Comparison:
    """Replay ``flights`` ``repeats`` times each with ``realism``; measure both sides."""
    sims = rp.replay([f.log for f in flights], realism, repeats=repeats, seed=seed, motor_tau_s=motor_tau_s)
    real = fl.metrics_table([f.metrics for f in flights])
    real.index = [f.name for f in flights]
    sim_metrics = [fl.flight_metrics(sims[k * repeats + r], f"{f.name}#{r}")
                   for k, f in enumerate(flights) for r in range(repeats)]  # fmt: skip
    sim = fl.metrics_table(sim_metrics)
    sim["flight"] = [name.split("#")[0] for name in sim.index]
    rows = []
    ci = fl.summary([f.metrics for f in flights])["ci95"]
    for field, what, scale, unit in FIGURES:
        r, s = _median_paired(real, sim, field)
        lo, hi = ci.get(field, (math.nan, math.nan))
        rows.append({"figure": what, "field": field, "unit": unit, "real": r * scale, "sim": s * scale,
                     "sim/real": s / r if r else math.nan, "real mean 95% CI low": lo * scale,
                     "real mean 95% CI high": hi * scale,
                     "sim mean": float(np.nanmean(sim[field])) * scale})  # fmt: skip
    table = pd.DataFrame(rows)
    both = pd.concat([real.assign(source="real", flight=real.index), sim.assign(source="sim")])
    return Comparison(realism, both.reset_index(drop=True), table, sims)


def loss(comparison: Comparison) -> float:
    """Sum over :data:`FIT_TARGETS` of the squared log-ratio of simulated to real medians."""
    t = comparison.table.set_index("field")
    total = 0.0
    for field in FIT_TARGETS:
        r, s = abs(t.loc[field, "real"]), abs(t.loc[field, "sim"])
        if not (math.isfinite(r) and math.isfinite(s)) or r == 0.0:
            continue
        total += math.log(max(s, 1e-6 * r) / r) ** 2
    return total


def measure_payload(flights: list[Flight], realism: RealismConfig, *, seed: int = 0,
                    motor_tau_s: float | None = None) -> float:  # fmt: skip
    """The payload [kg] whose hover command matches the real one (see the module docstring)."""
    bare = rp.replay([f.log for f in flights], realism.model_copy(update={"payload_kg": 0.0}), seed=seed,
                     motor_tau_s=motor_tau_s)  # fmt: skip
    ratios = []
    for f, s in zip(flights, bare, strict=True):
        real_cmd = f.log.loc[fl.tracking_mask(f.log, f.metrics), list(fl.MOTOR_COLUMNS)].to_numpy().mean()
        sm = fl.flight_metrics(s)
        sim_cmd = s.loc[fl.tracking_mask(s, sm), list(fl.MOTOR_COLUMNS)].to_numpy().mean()
        if np.isfinite(real_cmd) and sim_cmd > 0:
            ratios.append(real_cmd / sim_cmd)
    return float(np.clip(cf.MASS_KG * (np.median(ratios) - 1.0), 0.0, 0.03)) if ratios else 0.0


def measure_battery(flights: list[Flight]) -> tuple[float, float]:
    """``(battery_sag_v, battery_discharge_vps)`` by least squares over the flights' motors-on samples.

    The load is the logged motor command relative to its median while tracking (the hover load).
    """
    rows, rhs = [], []
    for f in flights:
        log, m = f.log, f.metrics
        if not math.isfinite(m.vbat_start_v):
            continue
        cmd = log[list(fl.MOTOR_COLUMNS)].to_numpy().mean(axis=1)
        hover = np.median(cmd[fl.tracking_mask(log, m)])
        load = np.where(cmd > fl.MOTORS_ON_PWM, cmd / hover, 0.0)
        dt = np.gradient(log["t"].to_numpy())
        used = np.cumsum(load * dt)
        on = load > 0
        rows.append(np.stack([load[on], used[on]], axis=1))
        rhs.append(m.vbat_start_v - log["pwr_pm_vbat"].to_numpy()[on])
    if not rows:
        return 0.0, 0.0
    A, b = np.concatenate(rows), np.concatenate(rhs)
    (sag, discharge), *_ = np.linalg.lstsq(A, b, rcond=None)
    return float(np.clip(sag, 0.0, 2.0)), float(np.clip(discharge, 0.0, 0.1))


@dataclass
class FitResult:
    realism: RealismConfig
    comparison: Comparison
    history: pd.DataFrame  # every setting tried: the searched terms and the loss


def fit(
    flights: list[Flight], start: RealismConfig, *, repeats: int = 4, seed: int = 0, passes: int = 2,
    grid: dict[str, tuple[float, ...]] | None = None, motor_tau_s: float | None = None,
    on_progress: Callable[[int, int, str], None] | None = None, name: str = "calibrated",
) -> FitResult:  # fmt: skip
    """Fit ``start``'s error terms to ``flights`` (the module docstring says how).

    Args:
        flights: from :func:`load_flights`.
        start: the realism whose other terms the fit keeps (:data:`FIXED` set on it).
        repeats: replays per flight and setting (each its own episode seed).
        seed: seeds the replays; the same seed gives the same fit.
        passes: coordinate-descent passes over the searched terms.
        grid: the values tried per searched term (default :data:`SEARCH_GRID`).
        motor_tau_s: rotor lag of the replays (unset: the controller's).
        on_progress: told ``(done, total, what)`` after each replay.
        name: the fitted realism's name.
    """
    grid = grid or SEARCH_GRID
    total = 1 + passes * sum(len(v) for v in grid.values()) + 1
    done = [0]

    def tick(what: str) -> None:
        done[0] += 1
        if on_progress is not None:
            on_progress(done[0], total, what)

    payload = measure_payload(flights, start, seed=seed, motor_tau_s=motor_tau_s)
    tick("payload")
    sag, discharge = measure_battery(flights)
    current = start.model_copy(update={**FIXED, "name": name, "payload_kg": round(payload, 4),
                                       "battery_sag_v": round(sag, 3), "battery_discharge_vps": round(discharge, 5)})
    history = []
    cache: dict[tuple, tuple[float, Comparison]] = {}

    def score(cfg: RealismConfig) -> tuple[float, Comparison]:
        key = tuple(getattr(cfg, k) for k in grid)
        if key not in cache:
            c = compare(flights, cfg, repeats=repeats, seed=seed, motor_tau_s=motor_tau_s)
            cache[key] = (loss(c), c)
            history.append({**dict(zip(grid, key, strict=True)), "loss": cache[key][0]})
        return cache[key]

    for _ in range(passes):
        for term, values in grid.items():
            best = None
            for v in values:
                trial = current.model_copy(update={term: v})
                err, _ = score(trial)
                tick(f"{term} = {v:g}")
                if best is None or err < best[0] - 1e-12:
                    best = (err, v)
            current = current.model_copy(update={term: best[1]})
    current = current.model_copy(update={"motor_cut_delay_s": round(current.mocap_latency_s + FLIGHT_PERIOD_S, 4)})
    fitted = RealismConfig.model_validate(current.model_dump())
    _, comparison = score(fitted)  # the cut delay leaves a replay as it was (its motors stop as the log's did)
    tick("final")
    return FitResult(fitted, replace(comparison, realism=fitted), pd.DataFrame(history))
