# Issue 12: the agent on the controller a real flight uses. A residual on the baseline's guidance law.
# Differences from tornado.yaml (the first bundled agent) and why:
#   - controller crazyflie-pid (the firmware's PID at 1 kHz with rotor lag) and the scenarios' full
#     realism (true delays, radio latency, pad velocity from mocap, lagged noisy velocity estimate):
#     what a real flight flies, so what eval measures;
#   - action_mode residual, action_scale_m 0.15, zero_init_actor: action 0 is the baseline's guidance
#     law fed by the observation (measured: same success and offsets as the EKF+PID baseline, 100
#     episodes seed 1); the agent learns the correction that the law lacks on moving pads;
#   - chase episodes mixed in: half of the linear pads run straight away for 3 s first;
#   - reward: the success bonus falls over the first 10 cm of offset (precision_scale_m 0.1, weight
#     0.9) and being off-centre within 0.3 m above the pad costs centring_k per m per step;
#   - exploration noise 0.1 (of 0.15 m: 1.5 cm), learning from 5 k steps: it starts from a working law.
name: tornado-residual
seed: 1
env:
  controller: crazyflie-pid
  policy_hz: 30
  action_scale_m: 0.15
  action_mode: residual
  guidance: {lookahead_s: 0.3, max_step_m: 0.3, approach_height_m: 0.35, descend_radius_m: 0.25,
             descend_step_m: 0.15, final_height_m: 0.08}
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
  reward: {zeta: 0.5, time_penalty: 0.2, precision_weight: 0.9, precision_scale_m: 0.1, centring_k: 1.0}
train:
  steps: 300000
  n_envs: 32
  net_arch: [256, 256]
  learning_rate: 0.0003
  buffer_size: 1000000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.99
  tau: 0.005
  gradient_steps: 8
  policy_delay: 2
  action_noise: 0.1
  fused_adam: true
  zero_init_actor: true
  torch_threads: 1
  eval_every_steps: 50000
  eval_episodes: 40
  eval_scenarios: [lmpl, cmpl, ctl, chase]
  checkpoint_every_s: 180
