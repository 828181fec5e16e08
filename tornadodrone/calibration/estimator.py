"""Our onboard estimator on a real flight's own sensor data, against the estimate the drone logged.

:func:`replay_estimator` feeds the logged Vicon position (``mocap_latency_s`` late, as the drone
received it) and the logged accelerometer (rotated to the world with the Vicon attitude, gravity
removed) through :func:`tornadodrone.env.onboard.run_estimator`, one predict and update per log
row, and returns the estimate in the log's columns. :func:`estimator_check` measures, per
flight, how far that estimate lies from the logged ``stateEstimate`` and how both lag Vicon.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation

from tornadodrone.calibration import flightlog as fl
from tornadodrone.env import crazyflie as cf
from tornadodrone.env import onboard
from tornadodrone.profiles import RealismConfig


def replay_estimator(log: pd.DataFrame, mocap_latency_s: float) -> pd.DataFrame:
    """``log`` with ``est_stateEstimate_*`` replaced by our estimator's output on its sensor data."""
    t = log["t"].to_numpy()
    pos = log[["px", "py", "pz"]].to_numpy()
    frames = np.stack([np.interp(t - mocap_latency_s, t, pos[:, j]) for j in range(3)], axis=1)
    quat = log[["qx", "qy", "qz", "qw"]].to_numpy()
    quat = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    acc_body = log[["imu_acc_x", "imu_acc_y", "imu_acc_z"]].to_numpy() * cf.GRAVITY_MPS2
    acc = Rotation.from_quat(quat).apply(acc_body) - [0.0, 0.0, cf.GRAVITY_MPS2]
    params = onboard.make_params(1000, RealismConfig(onboard_estimator=True))
    period = float(np.median(np.diff(t)))
    params = params._replace(period_s=period)  # one row is one predict
    est = onboard.run_estimator(frames, acc, params)
    out = log.copy()
    for j, a in enumerate("xyz"):
        out[f"est_stateEstimate_{a}"] = est[:, j]
        out[f"est_stateEstimate_v{a}"] = est[:, 3 + j]
    return out


def estimator_check(flights, mocap_latency_s: float) -> pd.DataFrame:
    """Per flight (``fit.Flight``): our estimate against the logged one, and each one's lag behind Vicon.

    Columns: ``flight``, ``ours_vs_logged_xy_mm`` (mean horizontal distance while tracking),
    ``logged_lag_ms`` and ``ours_lag_ms`` (as :func:`~tornadodrone.calibration.flightlog.flight_metrics`
    measures the lag).
    """
    rows = []
    for f in flights:
        ours = replay_estimator(f.log, mocap_latency_s)
        m = fl.flight_metrics(ours, f.name)
        sel = fl.tracking_mask(f.log, f.metrics)
        d = np.hypot(ours.loc[sel, "est_stateEstimate_x"] - f.log.loc[sel, "est_stateEstimate_x"],
                     ours.loc[sel, "est_stateEstimate_y"] - f.log.loc[sel, "est_stateEstimate_y"])  # fmt: skip
        rows.append({"flight": f.name, "ours_vs_logged_xy_mm": 1000 * float(d.mean()) if sel.any() else math.nan,
                     "logged_lag_ms": 1000 * f.metrics.est_lag_s, "ours_lag_ms": 1000 * m.est_lag_s})  # fmt: skip
    return pd.DataFrame(rows)
