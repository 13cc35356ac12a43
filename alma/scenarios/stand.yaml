# The robot starts in the SRDF standing pose with the arm up, a few mm above the ground,
# and stands for 10 s under joint PD + gravity compensation through the feet (400 Hz).
name: stand
description: ANYmal B + Jaco2 standing in the nominal pose (joint PD + contact gravity compensation)
duration: 10.0
plant:
  time_step: 0.001
  discrete_contact_approximation: sap
  contact_model: point
  penetration_allowance: 0.0005
ground_friction: 0.8
initial_pose:
  base_xy: [0.0, 0.0]
  base_yaw: 0.0
  drop_height: 0.005
controller: !JointPd
  rate_hz: 400.0
  kp_leg: 300.0
  kd_leg: 8.0
  arm_frequency_hz: 6.0
  arm_damping_ratio: 0.9
  gravity_compensation: true
outputs:
  record: true
  metrics: true
  diagram: true
  record_fps: 32.0
