# Dry run through everything real: cflib over UDP to the Crazyflie emulator, and the poses over
# VRPN (VRPN's own vrpn_Tracker_Server, built by tools/build_vrpn_feeder.sh) read back through
# the motioncapture package, as a Vicon/OptiTrack VRPN bridge would serve them.
name: dry-run-vrpn
flight:
  uri: udp://127.0.0.1:19850
  mocap: {type: vrpn, host: "127.0.0.1:3883", drone_body: cf, pad_body: pad, connect_timeout_s: 3.0,
          noise_m: 0.001, rate_hz: 100.0}
  start_height_m: 1.2
  emulator:
    scenario: lmpl
    seed: 3
    drone_start_m: [-0.8, 0.0]
