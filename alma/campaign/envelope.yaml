# The campaign's Envelope (alma/campaign/trials.py), spelled out: the ranges trials are drawn
# from, and the nominal envelope (issue 16, item 3) inside which every trial must succeed.
#   alma campaign --envelope alma/campaign/envelope.yaml ...
# (the defaults of `Envelope()` are these values: tests/campaign checks it)
friction: {lo: 0.4, hi: 1.0}
payload_kg: {lo: 0.0, hi: 5.0}
push_impulse_ns: {lo: 0.0, hi: 60.0}
push_duration_s: {lo: 0.1, hi: 0.2}
push_time_s: {lo: 1.5, hi: 2.5}
base_angle_noise: {lo: 0.0, hi: 0.005}
velocity_noise: {lo: 0.0, hi: 0.05}
joint_noise: {lo: 0.0, hi: 0.002}
torque_noise: {lo: 0.0, hi: 0.5}
base_position_noise: {lo: 0.0, hi: 0.002}
imu_noise_scale: {lo: 0.5, hi: 3.0}
imu_bias_scale: {lo: 0.5, hi: 3.0}
latency_ticks: [1, 2]
mass_error: 0.1
nominal_friction_min: 0.5
nominal_payload_max_kg: 2.5
nominal_push_fraction: 0.8
nominal_latency_max_ticks: 2
nominal_mass_error_max: 0.1
nominal_estimator: true
# experiments/push_margins (README): force direction (deg, world, robot facing +x), phase of
# the trot cycle, impulse survived (N·s, 0.1 s pushes)
push_margins:
  - {force_deg: 180.0, phase: 0.0, impulse_ns: 67.5}
  - {force_deg: 180.0, phase: 0.25, impulse_ns: 68.8}
  - {force_deg: 180.0, phase: 0.5, impulse_ns: 53.8}
  - {force_deg: 180.0, phase: 0.75, impulse_ns: 68.8}
  - {force_deg: 90.0, phase: 0.0, impulse_ns: 40.0}
  - {force_deg: 90.0, phase: 0.25, impulse_ns: 43.8}
  - {force_deg: 90.0, phase: 0.5, impulse_ns: 35.0}
  - {force_deg: 90.0, phase: 0.75, impulse_ns: 42.5}
  - {force_deg: 135.0, phase: 0.0, impulse_ns: 53.8}
  - {force_deg: 135.0, phase: 0.25, impulse_ns: 48.8}
  - {force_deg: 135.0, phase: 0.5, impulse_ns: 27.5}
  - {force_deg: 135.0, phase: 0.75, impulse_ns: 56.2}
