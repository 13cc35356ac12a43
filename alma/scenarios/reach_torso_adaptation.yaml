# Reach with torso orientation adaptation (Sec. IV-B, Figs. 3 and 8): the gripper is sent to
# ground targets — in front (the torso's pitch helps, Fig. 8 frame 1) and behind-beside (its roll
# and yaw help, frame 2) — held there, with the adaptation task (eq. 3) on.
# experiments/reach_torso_adaptation.py runs it with and without the task and reports the reach
# gained. Targets are the gripper waypoints (offsets from the initial gripper pose, world
# frame): each pair of equal consecutive waypoints is a hold, measured by the experiment.
name: reach_torso_adaptation
description: Reach ground targets in front and behind-beside, with and without torso orientation adaptation (Figs. 3/8)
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
