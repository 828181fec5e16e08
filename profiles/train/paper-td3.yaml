# The paper's training table (TornadoDrone, Table I), as written: TD3, MlpPolicy, lr 1e-4,
# buffer 1e6, batch 100, learning starts 100, ReLU, 512-512-256-128, Adam, 20 s episodes,
# 5 M initial steps on one environment. It runs as written, but that net at one environment
# needs about a day on 2 CPU cores (docs/agent.md).
name: paper-td3
seed: 0
env:
  controller: dsl          # the DSL PID at 240 Hz; tornado.yaml trains on crazyflie-pid
  policy_hz: 30
  episode_s: 20.0
  action_scale_m: 0.1
  pad:
    motions: [static, linear, curved, complex]
  wind:
    training: {episode_prob: 0.2, step_prob: 0.2, max_force_n: 0.005}
train:
  steps: 5000000
  n_envs: 1
  net_arch: [512, 512, 256, 128]
  learning_rate: 0.0001
  buffer_size: 1000000
  batch_size: 100
  learning_starts: 100
  gradient_steps: 1
  action_noise: 0.1
  fused_adam: false
  torch_threads: 1
  eval_every_steps: 100000
  checkpoint_every_s: 300
