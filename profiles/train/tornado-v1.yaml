# The first bundled agent's recipe (its actor: tests/data/tornado-v1.safetensors, a test fixture):
# DSL PID, offset actions. The bundled agent is tornado.yaml's.
# Differences from the paper (paper-td3.yaml) and why:
#   - net 256-256 instead of 512-512-256-128: several times more gradient steps per second on a
#     CPU, which matters more than width within an hour;
#   - 32 batched envs with 8 gradient steps per VecEnv step (4 env steps per gradient step),
#     batch 128, lr 1e-3: the paper's 5 M steps at one env would take a day;
#   - action_scale_m 0.25 instead of 0.1: with the DSL PID (P 0.4, D 0.2) a target 0.1 m ahead
#     caps the drone at ~0.2 m/s, below the pad's 0.46 m/s; 0.25 m allows ~0.5 m/s;
#   - reward: zeta 0.5 and a time penalty of 0.2 inside the tanh, because with hovering free
#     (zeta 0.2, no time penalty) TD3 settles on hovering above the pad until the time-out;
#     precision_weight 0.8 scales the success bonus down with the touchdown offset, because
#     a flat bonus pays landings anywhere on the pad;
#   - all pad-motion families, the paper's random force, a randomised impeller, and the
#     a light realism (mocap noise, latency, mass and motor randomisation) in every episode mix;
#   - exploration noise 0.2.
name: tornado-v1
seed: 1
env:
  controller: dsl          # this agent flies the DSL PID at 240 Hz; tornado.yaml trains on crazyflie-pid
  policy_hz: 30
  action_scale_m: 0.25
  pad:
    motions: [static, linear, curved, complex]
    tilt_max_deg: 10.0
  wind:
    training: {episode_prob: 0.2, step_prob: 0.2, max_force_n: 0.005}
    impeller: {rpm: 0.0, rpm_range: [3000.0, 9000.0], episode_prob: 0.5}
  realism: {mocap_noise_m: 0.001, latency_s: 0.01, mass_rand: 0.1, motor_rand: 0.05}
  reward: {zeta: 0.5, time_penalty: 0.2, precision_weight: 0.8}
train:
  steps: 800000
  n_envs: 32
  net_arch: [256, 256]
  learning_rate: 0.001
  buffer_size: 1000000
  batch_size: 128
  learning_starts: 20000
  gamma: 0.99
  tau: 0.005
  gradient_steps: 8
  policy_delay: 2
  action_noise: 0.2
  fused_adam: true
  torch_threads: 1
  eval_every_steps: 100000
  eval_episodes: 40
  eval_scenarios: [lmpl, cmpl, ctl, lmpl-wd-8500]
  checkpoint_every_s: 180
