# The calibrated drone: the realism `tornado calibrate --fit` fits to the 21 real Crazyflie 2.1
# flights of NanoBench (BSD-3; 20 climbed and are replayed), written by
#   tornado calibrate ../shared/data/nanobench --realism ideal --fit --repeats 4 --seed 0
# (docs/world.md, "Calibration"). It starts from `ideal` (the sensing and radio gaps) and adds the
# drone's own: the onboard Kalman estimate in the loop, a coloured force disturbance, the payload
# the real motors carry, battery sag, bounce on touchdown and the flight loop's motor-cut delay.
# Measured: payload_kg (hover motor command), battery_* (logged voltage). Searched:
# mocap_latency_s, force_noise_n, thrust_tilt_deg, restitution. Derived: motor_cut_delay_s.
mocap_noise_m: 0.001
latency_s: 0.01
mass_rand: 0.1
motor_rand: 0.05
latency_model: delay
command_latency_s: 0.005
pad_velocity: mocap
pad_velocity_tau_s: 0.05
velocity_tau_s: 0.01
velocity_noise_mps: 0.01
name: calibrated
onboard_estimator: true
mocap_latency_s: 0.008
mocap_bias_m: 0.0
mocap_dropout: 0.0
acc_noise_mps2: 0.5
acc_bias_mps2: 0.0
thrust_tilt_deg: 0.0
rotor_spread: 0.0
force_noise_n: 0.006
torque_noise_nm: 0.0
disturbance_tau_s: 0.2
payload_kg: 0.0158
battery_sag_v: 0.689
battery_discharge_vps: 0.00294
restitution: 0.4
motor_cut_delay_s: 0.018
