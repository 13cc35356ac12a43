# Reaching for ground targets in front of and beside the robot, gripper pointing down. The
# targets lie beyond what the arm reaches from a level torso; torso orientation adaptation
# (eq. 3) tilts the base towards the gripper. `python -m experiments.reach_torso_adaptation
# --scenario reach_ground` runs it with and without the adaptation task and reports the reach gained.
name: reach_ground
description: WBC standing - reach ground targets in front and beside (torso orientation adaptation)
duration: 12.0
controller: !Wbc
  torso_adaptation: true
  gains:
    com_xy: {weight: 20.0, kp: [80.0], kd: [18.0]}
    torso_height: {weight: 5.0, kp: [150.0], kd: [25.0]}
    # Table I's torso orientation task, beside the adaptation task in level 2 (as in the paper):
    # at rest the adaptation's constant demand k_d·ω_des balances the orientation task's
    # k_p·e, so the torso tilts by about k_d|ω_des|/150 rad towards the target.
    torso_orientation: {weight: 1.0, kp: [150.0], kd: [25.0]}
    swing_foot: {weight: 1.0, kp: [400.0], kd: [40.0]}
    # k_p: the shoulder speed asked along r̂_SG (eq. 3); with k_d it sets the tilt (above).
    torso_adaptation: {weight: 1.0, kp: [10.0], kd: [4.0]}
    gripper_motion: {weight: 1.0, kp: [300.0, 300.0, 300.0, 400.0, 400.0, 400.0], kd: [35.0, 35.0, 35.0, 40.0, 40.0, 40.0]}
    gripper_wrench: {weight: 1.0, kp: [0.0], kd: [0.0]}
    contact_wrench_min: {weight: 0.0001, kp: [0.0], kd: [0.0]}
references:
  gripper_waypoints:
    - {t: 0.0, xyz: [0.0, 0.0, 0.0], rpy_deg: [0, 0, 0]}
    - {t: 3.0, xyz: [0.16, -0.01, -0.85], rpy_deg: [0, 90, 0]}
    - {t: 6.0, xyz: [0.16, -0.01, -0.85], rpy_deg: [0, 90, 0]}
    - {t: 9.0, xyz: [-0.64, 0.74, -0.85], rpy_deg: [0, 90, 90]}
    - {t: 12.0, xyz: [-0.64, 0.74, -0.85], rpy_deg: [0, 90, 90]}
