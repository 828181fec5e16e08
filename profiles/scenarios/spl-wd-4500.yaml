# SPL-WD-4500 — Static pad, impeller at 4500 rpm.
# Paper section V scenario. Copy this file and change any field; unlisted fields take the
# defaults documented in profiles/default.yaml.
name: SPL-WD-4500
seed: 0
env:
  controller: crazyflie-pid  # the firmware PID a real flight uses, at 1 kHz with the 0.03 s rotor lag; --controller dsl: 240 Hz, no lag
  episode_s: 20.0
  pad:
    motions: [static]
    max_axis_speed_mps: 0.46
  wind:
    impeller:
      rpm: 4500.0          # 64 mm EDF 0.3 m from the pad centre, blowing across it (jet model: profiles/default.yaml)
  landing:                 # success: touchdown on the top, inside the footprint, then 0.5 s on it
    max_speed_mps: 1.0
    max_tilt_deg: 30.0
    dwell_s: 0.5
    crash_tilt_deg: 60.0
  realism:                 # the sim-to-real gaps, on by default in every scenario
    mocap_noise_m: 0.001   # sigma of Vicon position noise
    latency_s: 0.01        # observation latency
    mass_rand: 0.1         # mass within +-10 %
    motor_rand: 0.05       # kf, km within +-5 %
    latency_model: delay   # a true delay: the measurement of latency_s ago (nearest physics step)
    command_latency_s: 0.005   # radio: setpoints reach the onboard controller 5 ms late (stated estimate)
    pad_velocity: mocap    # pad velocity from mocap: finite differences + 50 ms low-pass, as flown
    pad_velocity_tau_s: 0.05
    velocity_tau_s: 0.01   # onboard velocity estimate lags ~ one Kalman predict period (100 Hz)
    velocity_noise_mps: 0.01   # ... and carries 1 cm/s noise (stated estimate)
evaluation:
  episodes: 100
  seed: 1
baseline:                  # the section's own constants (the defaults) fly with dsl
  crazyflie_pid:           # tuned for crazyflie-pid: scripts/tune_baseline.py --radius-speed 0:0,0.45:0,4:0.5, 60 episodes per
    lookahead_s: 0.5       # motion family, seed 5 (success 1.000 over spl/lmpl/cmpl/ctl, mean offset 2.31 cm; the fixed
    descend_radius_m: 0.1  # radius of before, lookahead 0.3, radius 0.25: 0.996, 4.52 cm)
    descend_radius_speed_s: 0.45   # the radius grows by 0.45 s x the filtered pad speed
    descend_step_m: 0.15
