# Dry run: fly the bundled agent through unmodified cflib over its UDP link to our Crazyflie
# emulator, which flies the LMPL scenario's world (pad moving in straight runs with sudden turns).
# The sim mocap reads drone and pad poses from that world at 100 Hz with 1 mm noise.
name: dry-run
flight:
  uri: udp://127.0.0.1:19850
  policy: null               # the bundled agent (tornadodrone/policies/tornado.safetensors)
  mocap: {type: sim, noise_m: 0.001, rate_hz: 100.0}
  arena_min_m: [-2.5, -2.5, -0.1]
  arena_max_m: [2.5, 2.5, 2.5]
  start_height_m: 1.2        # take off here, then the agent takes over
  takeoff_s: 2.0
  setpoint_hz: 100.0
  touchdown_height_m: 0.02   # touching [m]: a resting cf2x's centre is 1.25 cm up; in ground effect it floats at 3.5-4.5 cm
  land_s: 2.0
  safety:
    connect_timeout_s: 5.0
    mocap_stale_s: 0.1
    hold_before_land_s: 0.5
    link_silent_s: 0.3
    tilt_limit_deg: 45.0
    battery_warn_v: 3.8
    battery_critical_v: 3.7
    max_flight_s: 40.0
  emulator:
    scenario: lmpl
    seed: 3
    drone_start_m: [-0.8, 0.0]
    faults: {silent_after_s: null, close_after_s: null, low_battery: false, drop_prob: 0.0, mocap_pause_after_s: null}
