# CHASE — a linear pad that runs straight away from the drone's start at 0.46 m/s for 3 s
# before its first turn, no wind (issue 11: the paper's linear pads turn back within ~1 m).
# Copy this file and change any field; unlisted fields take the defaults documented in
# profiles/default.yaml.
name: CHASE
seed: 0
env:
  controller: crazyflie-pid  # the firmware PID a real flight uses, at 1 kHz with the 0.13 s rotor lag; --controller dsl: 240 Hz, no lag
  episode_s: 20.0
  pad:
    motions: [linear]
    max_axis_speed_mps: 0.46
    speed_mps: [0.46, 0.46]  # horizontal speed; lowered where a component would pass 0.46
    linear_away_s: 3.0       # straight away from the drone's start, no turn, for 3 s
  landing:                 # success: touchdown on the top, inside the footprint, then 0.5 s on it
    max_speed_mps: 1.0
    max_tilt_deg: 30.0
    dwell_s: 0.5
    crash_tilt_deg: 60.0
  realism:                 # the drone as real flights show it (profiles/realism/); 'ideal' for the ideal drone
    base: calibrated
    payload_kg: 0.0        # the paper's drone, not the calibration flights' one: they carried 16 g more
evaluation:
  episodes: 100
  seed: 1
baseline:                  # the section's own constants (the defaults) fly with dsl
  crazyflie_pid:           # tuned for crazyflie-pid (round 6): the radius measured from the pad 0.05 s ahead, not
    lookahead_s: 0.55      # from the aim point; first at 300 episodes per motion family, seed 5, of the best of a
    descend_radius_m: 0.1  # 60-episode grid (results/issue12/round6/ baseline_dla.txt, baseline_check.txt): success
    descend_radius_speed_s: 0.0    # 0.9967 at 2.06 cm; round 4's (lookahead 0.5, radius 0.1 + 0.45 s x speed
    descend_lookahead_s: 0.05      # from the aim point): 0.9958 at 2.24 cm
    descend_step_m: 0.15
    final_push_m: 0.2     # round 10: 5, 10, 20, 30 cm, the rest as above, 200 episodes per family, seed 7
    max_step_speed_s: 0.8 # round 11: the step cap 0.3 m + 0.8 s x pad speed (0.25/0.3 m x 0-1.5 s, the rest as above, seed 7)
    settle_speed_mps: 0.3 # round 13: over a still pad, descend once under 0.3 m/s relative to it (off, 0.05-0.5 m/s;
                          # 200 episodes, seed 7, on spl-ctl, chase and both spl-wd: 1.805 cm, off 1.806)
