# The ideal drone: the sim-to-real gaps of sensing and the plant that `calibrated` starts from
# (mocap noise, observation and radio latency, mass and motor spread, pad velocity from mocap),
# but the onboard controller flies on the true state, nothing of the drone's own disturbs it,
# and touchdown cuts the motors at first contact. Kept for comparison with `calibrated`.
name: ideal
mocap_noise_m: 0.001       # sigma of Vicon position noise in the agent's observation
latency_s: 0.01            # observation latency
mass_rand: 0.1             # mass within +-10 %
motor_rand: 0.05           # kf, km within +-5 %
latency_model: delay       # a true delay: the measurement of latency_s ago (nearest physics step)
command_latency_s: 0.005   # radio: setpoints reach the onboard controller 5 ms late
pad_velocity: mocap        # pad velocity from mocap: finite differences + 50 ms low-pass, as flown
pad_velocity_tau_s: 0.05
velocity_tau_s: 0.01       # the agent's view of the drone's velocity lags ~ one Kalman predict period
velocity_noise_mps: 0.01   # ... and carries 1 cm/s noise
