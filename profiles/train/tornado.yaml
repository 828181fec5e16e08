# The bundled agent's recipe: TD3 on the controller a real flight uses, in the calibrated world,
# as a residual on a guidance law. `tornado train` trains it, evaluates it and writes its card in
# about 10 min on 2 CPU cores (docs/agent.md).
# Differences from the paper (paper-td3.yaml) and why:
#   - controller crazyflie-pid (the firmware's PID at 1 kHz with its 0.13 s rotor lag) in the
#     calibrated realism the scenarios fly (onboard Kalman estimate in the loop, late and noisy
#     mocap, force disturbance, battery sag, bounce), without the calibration flights' payload,
#     mass within +-15 %: close to what a real flight flies;
#   - action_mode residual (action 0 = the guidance law below, fed by the observation) with
#     action_scale_m 0.1 and zero_init_actor, instead of an offset from the drone: the law alone
#     lands nearly as often as the baseline, so training starts from a policy that lands, and an
#     offset agent (tornado-v1.yaml) lands further off than the baseline;
#   - the guidance law's constants: where to go, the re-tuned baseline's (lookahead 0.55 s, for
#     the firmware PID trails a moving target by about 0.5 s x speed; descend within 0.08 m of the
#     pad 0.05 s ahead; a step cap growing with the pad's speed), with the descend radius growing
#     above 0.5 m/s of pad speed; how to come down, the agent's own (steps of 0.15 m and a 0.05 m
#     final push, against the baseline's 0.2 m and 0.3 m: a slower touchdown the network's height
#     residual has time to place); and the residual's shape (the horizontal part a quarter, and
#     only after the pad turns);
#   - observation clip ranges 1 m / 1 m/s instead of 3 m / 3 m/s: the guidance law does the long
#     approach, the network needs resolution near the pad;
#   - chase episodes mixed in: half of the linear pads run straight away for 3 s first;
#   - reward: zeta 0.5 and a time penalty 0.2 (landing pays), the success bonus falls to 0 over the
#     first 8 cm of offset (precision_scale_m, weight 1.0) and being off-centre within 0.3 m above the
#     pad costs 2 per m per step (centring_k): the paper scores precision, so the reward does too;
#   - net 128-128 on one torch thread (two run 9 % faster on an idle 2-core machine and 3.2x slower
#     beside one busy process: benchmarks/bench_threads.py), 32 envs, 8 gradient steps of batch 256 per VecEnv step,
#     lr 3e-4, exploration noise 0.1 (1 cm), learning from 5 k steps, 450 k steps: on 2 cores the
#     gradient step is the cost (3.7 ms at 128-128 against 10 ms at 256-256 on one thread), and
#     the paper's 512-512-256-128 at 5 M steps would take a day. Offsets still fall between 300 k
#     and 450 k steps (docs/agent.md), so the agent is the final actor, not the best-evaluated one.
name: tornado
seed: 1
env:
  controller: crazyflie-pid
  policy_hz: 30
  action_mode: residual
  action_scale_m: 0.1
  guidance: {lookahead_s: 0.55, max_step_m: 0.3, max_step_speed_s: 1.0, approach_height_m: 0.35,
             descend_radius_m: 0.08, descend_radius_speed_s: 1.0, descend_radius_speed_above_mps: 0.5,
             descend_lookahead_s: 0.05, descend_step_m: 0.15, final_height_m: 0.08, final_push_m: 0.05,
             settle_speed_mps: 0.1, settle_still_below_mps: 0.1, residual_xy_gain: 0.25,
             residual_xy_turn_window_s: 1.0, residual_xy_turn_still_mps: 0.1, residual_xy_turn_full_mps: 0.2}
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
