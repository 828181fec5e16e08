# Round 5 experiment: the bundled recipe on the re-tuned law with no reward for landing sooner (time_penalty 0, gamma 0.995).
name: tornado-notime-r
seed: 1
env:
  controller: crazyflie-pid
  policy_hz: 30
  action_mode: residual
  action_scale_m: 0.1
  guidance: {lookahead_s: 0.5, max_step_m: 0.3, approach_height_m: 0.35, descend_radius_m: 0.1, descend_radius_speed_s: 0.45,
             descend_step_m: 0.15, final_height_m: 0.08}
  observation: {angle_rad: 0.8, velocity_xy_mps: 1.5, velocity_z_mps: 1.0, angular_velocity_rad_s: 6.0,
                rel_position_xy_m: 1.0, rel_position_z_m: 1.0, rel_velocity_xy_mps: 1.0, rel_velocity_z_mps: 1.0}
  pad:
    motions: [static, linear, curved, complex]
    tilt_max_deg: 10.0
    linear_away_s: 3.0
    linear_away_prob: 0.5
  wind:
    training: {episode_prob: 0.2, step_prob: 0.2, max_force_n: 0.005}
    impeller: {rpm: 0.0, rpm_range: [3000.0, 9000.0], episode_prob: 0.5}
  realism:
    mocap_noise_m: 0.001
    latency_s: 0.01
    mass_rand: 0.15
    motor_rand: 0.05
    latency_model: delay
    command_latency_s: 0.005
    pad_velocity: mocap
    pad_velocity_tau_s: 0.05
    velocity_tau_s: 0.01
    velocity_noise_mps: 0.01
  reward: {zeta: 0.5, time_penalty: 0.0, precision_weight: 1.0, precision_scale_m: 0.08, centring_k: 2.0}
train:
  steps: 400000
  n_envs: 32
  net_arch: [256, 256]
  learning_rate: 0.0003
  buffer_size: 1000000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.995
  tau: 0.005
  gradient_steps: 8
  policy_delay: 2
  action_noise: 0.1
  fused_adam: true
  zero_init_actor: true
  torch_threads: 1
  eval_every_steps: 50000
  eval_episodes: 40
  eval_scenarios: [spl, lmpl, cmpl, ctl, chase]
  checkpoint_every_s: 180
