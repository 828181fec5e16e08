"""Read Crazyflie flight logs (real NanoBench flights or simulated ones in the same layout) and measure them.

:mod:`tornadodrone.calibration.flightlog` reads a log, measures tracking, jitter, onboard-estimate error and lag,
battery and the landing of each flight, and summarises a set of flights for calibrating the simulator.
"""
