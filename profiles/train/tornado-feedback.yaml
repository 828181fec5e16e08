# The bundled agent's recipe (tornado.yaml) on the guidance law with its feedback term, the
# network's residual in height only (docs/agent.md, "The feedback term"). Differences from
# tornado.yaml and why:
#   - guidance feedback_gain 1.0, feedback_damping_s 0.5 (at most 2.5 cm per axis): the target
#     leans against the drone's offset from the pad and its relative velocity, a stiffer, damped
#     loop around the firmware's position PID; the baseline with the same term lands 0.3-1.0 cm
#     closer on every table scenario (docs/controllers.md);
#   - residual_xy_gain 0 (so no turn gate): on that law the network's horizontal residual lands
#     CMPL and CTL 0.13-0.18 cm further off than none, and the recipe does not learn the term
#     itself.
# Everything else is tornado.yaml's.
name: tornado-feedback
seed: 1
env:
  controller: crazyflie-pid
  policy_hz: 30
  action_mode: residual
  action_scale_m: 0.1
  guidance: {lookahead_s: 0.55, max_step_m: 0.3, max_step_speed_s: 1.0, approach_height_m: 0.35,
             descend_radius_m: 0.08, descend_radius_speed_s: 1.0, descend_radius_speed_above_mps: 0.5,
             descend_lookahead_s: 0.05, descend_step_m: 0.15, final_height_m: 0.08, final_push_m: 0.05,
             settle_speed_mps: 0.1, settle_still_below_mps: 0.1, residual_xy_gain: 0.0,
             feedback_gain: 1.0, feedback_damping_s: 0.5}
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
  realism: {base: calibrated, payload_kg: 0.0, mass_rand: 0.15}
  reward: {zeta: 0.5, time_penalty: 0.2, precision_weight: 1.0, precision_scale_m: 0.08, centring_k: 2.0}
train:
  steps: 450000
  n_envs: 32
  net_arch: [128, 128]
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
  eval_every_steps: 75000
  eval_episodes: 40
  eval_scenarios: [lmpl, cmpl, ctl, chase]
  checkpoint_every_s: 180
