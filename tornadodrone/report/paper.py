"""The paper's reported numbers (real flights with a Crazyflie 2.1, Vicon, UR10 pad), for reference columns."""

from __future__ import annotations

NOTE = "paper values are real-flight figures (Crazyflie 2.1, Vicon, UR10 pad), not simulation"

# Table I: success rate [%], agent and EKF + PID (None: not reported).
SUCCESS = {
    "SPL": (100.0, 80.0), "LMPL": (100.0, 20.0), "CMPL": (100.0, 40.0), "CTL": (60.0, 10.0),
    "SPL-WD-4500": (100.0, None), "SPL-WD-8500": (100.0, None),
    "LMPL-WD-4500": (91.67, None), "LMPL-WD-8500": (78.57, None),
}  # fmt: skip
# Table II: precision [cm] mean, std for agent then baseline.
PRECISION = {
    "SPL": (3.72, 0.15, 10.32, 2.85), "LMPL": (4.91, 1.62, 9.35, 4.79),
    "CMPL": (7.14, 1.82, 10.26, 5.60), "CTL": (10.41, 4.06, 15.28, 3.91),
}  # fmt: skip
# Table III: agent precision under wind [cm]: min, mean, std.
PRECISION_WIND = {
    "SPL-WD-4500": (2.38, 3.96, 1.58), "SPL-WD-8500": (3.48, 6.31, 1.99),
    "LMPL-WD-4500": (2.65, 5.88, 5.18), "LMPL-WD-8500": (3.26, 9.22, 9.47),
}  # fmt: skip
# Table IV: drone-vs-pad velocity correlation: mean, median, std, min, max (the paper prints a negative std for CTL).
CORRELATION = {
    "SPL": (0.1012, 0.1020, 0.0674, -0.0067, 0.1829), "LMPL": (0.5822, 0.6055, 0.1174, 0.3561, 0.7407),
    "CMPL": (0.5028, 0.4947, 0.2320, -0.0468, 0.7703), "CTL": (0.2340, 0.2153, -0.2399, -0.1106, 0.5369),
}  # fmt: skip
# Wind recognition (text of section V.B.4): Pearson > 0.9 without wind, > 0.5 with wind.
WIND_RECOGNITION_TEXT = "paper: Pearson > 0.9 in no-wind segments, > 0.5 in wind segments (x, y, z)"
