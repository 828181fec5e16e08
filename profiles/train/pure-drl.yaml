# The reference agent in the paper's formulation: TD3 whose action is the target's offset from the
# drone (no guidance law), trained on the bundled agent's world and budget (tornado.yaml: the
# calibrated world, crazyflie-pid, the same reward, net, steps and evaluation), so that `tornado
# report` shows what the guidance law and the residual add. Differences from tornado.yaml:
#   - action_mode offset, no guidance law, the paper's observation clip ranges (3 m, 3 m/s);
#   - action_scale_m 0.5 instead of the paper's 0.1: the firmware's position loop (kp 2, velocity
#     cap 1 m/s) flies an offset of 0.1 m at 0.2 m/s, below every moving pad; 0.5 m reaches the cap;
#   - the actor starts from a random init (zero_init_actor false), as the paper's;
#   - an action cost (reward action_k 0.1 per unit of squared action): in this world offsets that
#     jump by up to 0.5 m from one 30 Hz step to the next tip the drone past the 60 degree crash
#     tilt (random horizontal offsets: two episodes in three), while held offsets stay below 30
#     degrees; the cost makes the actor keep its offsets small where it does not need them;
#   - a start curriculum: training episodes start 0.2-0.25 m above the pad and within 0.1 m of it
#     first, and from the scenarios' start (0.6-1.5 m up, within 1 m) from 80 % of the steps on:
#     from the full start an actor that has not yet landed rarely finds a landing to learn from.
name: pure-drl
seed: 1
env:
  controller: crazyflie-pid
  policy_hz: 30
  action_mode: offset
  action_scale_m: 0.5
  pad:
    motions: [static, linear, curved, complex]
    tilt_max_deg: 10.0
    linear_away_s: 3.0
    linear_away_prob: 0.5
  wind:
    training: {episode_prob: 0.2, step_prob: 0.2, max_force_n: 0.005}
    impeller: {rpm: 0.0, rpm_range: [3000.0, 9000.0], episode_prob: 0.5}
  realism: {base: calibrated, payload_kg: 0.0, mass_rand: 0.15}
  reward: {zeta: 0.5, time_penalty: 0.2, precision_weight: 1.0, precision_scale_m: 0.08, centring_k: 2.0, action_k: 0.1}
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
  torch_threads: 1
  eval_every_steps: 75000
  eval_episodes: 40
  eval_scenarios: [lmpl, cmpl, ctl, chase]
  checkpoint_every_s: 180
  curriculum: {height_above_pad_m: [0.2, 0.25], radius_m: [0.0, 0.1], full_at: 0.8}
