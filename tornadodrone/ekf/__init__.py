"""The paper's baseline: a Kalman filter tracking the pad, driving the Crazyflie PID."""

from tornadodrone.ekf.baseline import EkfPidBaseline

__all__ = ["EkfPidBaseline"]
