# TornadoDrone default world and task. Every field shown is the default; a profile states only
# what it changes. SI units; angles in degrees where the name says _deg.
name: default
seed: 0
env:
  controller: dsl          # onboard controller: dsl (gym-pybullet-drones' DSLPIDControl) | crazyflie-pid (the firmware's PID)
  # physics_hz:            # unset: the controller's rate, dsl 240 Hz (gym-pybullet-drones' cf2x), crazyflie-pid 1000 Hz
  #                        # (the stabilizer tick; a pinned rate for crazyflie-pid must be a multiple of 500, >= 1000)
  # motor_tau_s:           # rotor-speed lag [s]; unset: dsl 0 (instant rotors), crazyflie-pid 0.13 (drone-models cf2x fit)
  policy_hz: 30            # agent decision rate; 8 physics steps per action at 240 Hz, 33 or 34 at 1000 Hz. Flight uses the same.
  episode_s: 20.0          # the paper's episode cap
  action_scale_m: 0.1      # paper eq. 5: target = position + 0.1 * action
  arena_m: [3.0, 3.0, 3.0] # |x| <= 3, |y| <= 3, z <= 3 m, else crash (arena)
  pad:
    size_m: 0.5            # the paper's 0.5 m cube; its top is the landing surface
    top_height_m: 0.5
    start_radius_m: 0.5
    motions: [static]      # drawn per episode from this list: static | linear | curved | complex
    max_axis_speed_mps: 0.46   # the paper's per-axis pad velocity bound
    speed_mps: [0.1, 0.46]
    segment_s: [1.5, 4.0]      # time between sudden direction changes (linear) / turn flips (curved)
    turn_rate_deg_s: [15.0, 60.0]
    region_radius_m: 1.0       # a linear or curved pad beyond this xy radius turns back
    linear_away_s: 0.0         # linear: first run straight away from the drone start this long (chase: 3.0)
    stop_prob: 0.0             # linear: chance that a direction change is an abrupt stop, at rest until the next
    vertical_speed_mps: [0.05, 0.15]  # complex: z velocity amplitude
    period_s: [3.0, 8.0]              # complex: sinusoid periods
    tilt_max_deg: 0.0                 # complex: pad roll/pitch amplitude (the UR10's 6-D motion)
    friction_mu: 0.5
  wind:
    training: null         # the paper's eq. 1-2 force; e.g. {episode_prob: 0.2, step_prob: 0.2, max_force_n: 0.005}
    impeller:              # round-jet model of the 64 mm EDF, see ImpellerConfig in profiles.py
      rpm: 0.0             # 0 = off; the paper tests 4500 and 8500
      rpm_range: null      # training: draw rpm per episode in [low, high] instead
      episode_prob: 1.0    # probability that an episode has the impeller on
      offset_m: 0.3        # nozzle 0.3 m from the pad centre ...
      height_m: 0.04       # ... 4 cm above the pad top, blowing across the centre
      azimuth_deg: 180.0
      force_ref_n: 0.2     # force at the nozzle at rpm_ref: 0.5 * rho * CdA * u0^2 = 0.5*1.2*0.006*7.6^2
      rpm_ref: 8500.0
      nozzle_radius_m: 0.032
      spread: 0.22         # jet half-width b(s) = r0 + spread * s
  start:
    height_above_pad_m: [0.6, 1.5]
    radius_m: [0.0, 1.0]
  landing:
    max_speed_mps: 1.0     # touchdown drone-vs-pad speed limit
    max_tilt_deg: 30.0     # touchdown tilt limit (vs the pad normal)
    dwell_s: 0.5           # must stay on the pad this long after touchdown
    crash_tilt_deg: 60.0
  observation:             # clip ranges; component / range lies in [-1, 1]
    angle_rad: 3.141592653589793
    velocity_xy_mps: 3.0
    velocity_z_mps: 2.0
    angular_velocity_rad_s: 10.0
    rel_position_xy_m: 3.0
    rel_position_z_m: 2.0
    rel_velocity_xy_mps: 3.0
    rel_velocity_z_mps: 2.0
  reward:                  # paper eq. 6-8 with our constants (the paper gives none)
    far_m: 2.0
    near_m: 0.1
    gamma: -1.0
    alpha: 20.0
    zeta: 0.2
    eta: 0.002
    q_max_m: 0.2
    beta: 0.5
    edge_margin_m: 0.05
    speed_allow_mps: 0.3
    speed_k: 0.5
    time_penalty: 0.0
    success_bonus: 50.0
    precision_weight: 0.0
    crash_penalty: -50.0
  realism:                 # off in training by default; scenarios turn it on
    mocap_noise_m: 0.0
    latency_s: 0.0
    mass_rand: 0.0
    motor_rand: 0.0
    latency_model: extrapolate   # extrapolate: x - latency_s * dx/dt; delay: a true delay (physics-rate ring)
    command_latency_s: 0.0       # radio: the onboard controller flies the setpoint sent this long ago
    pad_velocity: truth          # truth, or mocap: finite differences of measured pad positions + low-pass
    pad_velocity_tau_s: 0.05     # the low-pass's time constant (flight's 50 ms)
    velocity_tau_s: 0.0          # onboard velocity estimate: first-order lag on the true velocity
    velocity_noise_mps: 0.0      # ... plus Gaussian noise of this sigma
