# A real flight: Crazyflie 2.1 over Crazyradio, drone and pad tracked by Vicon (rigid bodies
# "cf" and "pad"). Set mocap.host to your Vicon DataStream server. `tornado fly --profile
# profiles/flight/vicon.yaml`; `--pad vrpn` (host HOST:3883) reads the same bodies over VRPN.
name: vicon
flight:
  uri: radio://0/80/2M/E7E7E7E7E7
  policy: null               # the bundled agent
  mocap: {type: vicon, host: "vicon", drone_body: cf, pad_body: pad, connect_timeout_s: 3.0}
  arena_min_m: [-2.0, -2.0, -0.1]
  arena_max_m: [2.0, 2.0, 2.0]
  start_height_m: 1.2
  takeoff_s: 2.5
  setpoint_hz: 100.0
  touchdown_height_m: 0.02   # resting: your drone's mocap origin height above the pad when it sits on it (cf2x centre: 1.25 cm) + ~1 cm
  land_s: 2.5
  safety:
    connect_timeout_s: 5.0
    mocap_stale_s: 0.1
    hold_before_land_s: 0.5
    link_silent_s: 0.3
    tilt_limit_deg: 45.0
    battery_warn_v: 3.8
    battery_critical_v: 3.7
    max_flight_s: 40.0
