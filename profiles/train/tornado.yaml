# The bundled agent's recipe: TD3 on the controller a real flight uses, as a residual on the
# baseline's guidance law. About half an hour per seed on 2 CPU cores (docs/agent.md).
# Differences from the paper (paper-td3.yaml) and why:
#   - controller crazyflie-pid (the firmware's PID at 1 kHz with rotor lag) and the sensing and
#     radio gaps of profiles/realism/ideal.yaml (true 10 ms delay, 5 ms radio, pad velocity from
#     mocap, lagged noisy velocity estimate), mass within +-15 %: close to what a real flight flies;
#   - action_mode residual (action 0 = the baseline's guidance law fed by the observation) with
#     action_scale_m 0.1 and zero_init_actor, instead of an offset from the drone: the law alone
#     lands like the baseline, so training starts from a policy that lands, and an offset agent
#     (tornado-v1.yaml) lands further off than the baseline;
#   - guidance lookahead 0.45 s (the plain law's: 0.3): with the firmware PID's position gain the
#     drone trails a moving target by ~0.5 s x speed; 0.45 s centres the landings but times out
#     more often, which the residual learns to fix;
#   - observation clip ranges 1 m / 1 m/s instead of 3 m / 3 m/s: the guidance law does the long
#     approach, the network needs resolution near the pad;
#   - chase episodes mixed in: half of the linear pads run straight away for 3 s first;
#   - reward: zeta 0.5 and a time penalty 0.2 (landing pays), the success bonus falls to 0 over the
#     first 8 cm of offset (precision_scale_m, weight 1.0) and being off-centre within 0.3 m above the
#     pad costs 2 per m per step (centring_k): the paper scores precision, so the reward does too;
#   - net 256-256, 32 envs, 8 gradient steps per VecEnv step, batch 256, lr 3e-4, exploration noise
#     0.1 (1 cm), learning from 5 k steps: the paper's 512-512-256-128 at 5 M steps would take a day.
# After training, the recipe's last step tunes the guidance law under the network on the selection
# seed, since one law does not fit every seed:
#   python scripts/tune_guidance.py RUN/final.safetensors OUT
# a staged grid of at most 145 settings (the law; then the residual's scales and the settle over a
# still pad; then the turn gate with the step cap and the push), ranked by success, then by how many
# scenarios land closer than the baseline, then by mean offset (docs/agent.md).
name: tornado
seed: 1
env:
  controller: crazyflie-pid
  policy_hz: 30
  action_mode: residual
  action_scale_m: 0.1
  guidance: {lookahead_s: 0.45, max_step_m: 0.3, approach_height_m: 0.35, descend_radius_m: 0.25,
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
  reward: {zeta: 0.5, time_penalty: 0.2, precision_weight: 1.0, precision_scale_m: 0.08, centring_k: 2.0}
train:
  steps: 400000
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
