# LMPL-DROPOUT: LMPL with 30 % of the onboard estimator's mocap frames lost. Not seen in
# training; one of the unseen conditions (`--scenario unseen`), compared with LMPL.
name: LMPL-DROPOUT
seed: 0
env:
  controller: crazyflie-pid  # the firmware PID a real flight uses, at 1 kHz with the 0.13 s rotor lag; --controller dsl: 240 Hz, no lag
  episode_s: 20.0
  pad:
    motions: [linear]
    max_axis_speed_mps: 0.46
  landing:                 # success: touchdown on the top, inside the footprint, then 0.5 s on it
    max_speed_mps: 1.0
    max_tilt_deg: 30.0
    dwell_s: 0.5
    crash_tilt_deg: 60.0
  realism:                 # the drone as real flights show it (profiles/realism/); 'ideal' for the ideal drone
    base: calibrated
    payload_kg: 0.0        # the paper's drone, not the calibration flights' one: they carried 16 g more
    mocap_dropout: 0.3     # unseen: 30 % of the mocap frames the onboard estimator fuses are lost (calibrated: 0)
evaluation:
  episodes: 100
  seed: 1
baseline:                  # the section's own constants (the defaults) fly with dsl
  crazyflie_pid:           # replace them under crazyflie-pid: tuned on a tuning seed (make tune-baseline)
    lookahead_s: 0.55      # aim over where the filter puts the pad this far ahead [s]
    descend_radius_m: 0.08  # descend only within this horizontal distance of the pad [m] ...
    descend_radius_speed_s: 0.0    # ... a fixed radius, not growing with the pad's speed [s]
    descend_lookahead_s: 0.05      # ... measured from the pad this far ahead, not from the aim point [s]
    descend_step_m: 0.2
    final_push_m: 0.3     # below final_height_m, aim this far under the pad top [m]: a shorter ground-effect float
    max_step_speed_s: 1.0 # step cap 0.3 m + this x pad speed [s]: the firmware PID trails its target by ~0.5 s x speed
    settle_speed_mps: 0.1 # over a still pad, descend only once slower than this relative to it [m/s]
