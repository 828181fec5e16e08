# `tornado emulate`: an emulated Crazyflie on udp://127.0.0.1:19850 that unmodified cflib
# programs fly (export CFLIB_URI=udp://127.0.0.1:19850 for bitcraze's examples).
# It flies the LMPL scenario's world without its pad (pad: false): a 2 cm tile lies still in its
# place, so programs flying anywhere round the origin meet nothing. --pad (or --scenario ID) flies
# the scenario's pad, a 0.5 m cube (LMPL's moves within ~1 m of the origin; --scenario spl: still).
name: emulator
emulate:
  host: 127.0.0.1
  port: 19850
  scenario: lmpl
  seed: 0
  drone_start_m: [-0.8, 0.0]   # rests here on the floor before take-off
  controller: crazyflie-pid    # the firmware's PID cascade at its 1 kHz tick (or dsl: gym-pybullet-drones' PID)
  pad: false                   # the scenario's pad is a 2 cm tile at rest (true: its 0.5 m cube, moving)
  decks: [bcFlow2, bcMultiranger, bcLedRing, bcColorLedTop, bcLighthouse4]   # reported present: the decks
                               # bitcraze's examples look for (flow, multi-ranger, LED ring, colour LED,
                               # lighthouse); --deck adds more
  auto_arm: true               # armed at power-on like a Crazyflie 2.x; false: arm through cflib
  arena_m: [10.0, 10.0, 5.0]   # setpoints beyond +-x, +-y or above z [m] are clipped, with a console line
  room_m: [5.0, 5.0, 2.5]      # walls round the origin the multi-ranger deck measures (seen, not felt); null: none
  status_period_s: 1.0
  vrpn: {enabled: false, port: 3883, drone_body: cf, pad_body: pad, rate_hz: 100.0, noise_m: 0.001}
