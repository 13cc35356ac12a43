# Opening a latched spring-loaded door by commanded contact forces while trotting through
# (Sec. V-C, Figs. 7 and 9). The door (models/door.sdf, made from the `door:` numbers below:
# change its width, hinge side, spring, damping, lever handle and latch here) is a push door
# 1.05 m ahead; the behaviour is told only the handle's pose. The gripper servoes onto the handle
# and takes it (in the simulator, within 1 cm and 0.1 rad the closing gripper pulls itself on,
# then a weld holds it). The unlock: a wrench planned offline pushes the lever handle down and
# towards the door until the measured gripper shows the handle turned or the door moving (the
# latch lets go past the handle's 25°). Then the gripper's contact wrench task pushes with a force
# whose direction follows the estimated door angle and whose magnitude regulates the handle's
# speed; past 3° open the robot trots forward through the doorway. experiments/door.py plots the
# commanded vs estimated gripper force and the front feet's forces (Fig. 9). `door_stuck` is
# the same door with a handle too stiff for the planned wrench.
name: door
description: Unlatch a spring-loaded door, push it open by a gripper force, trot through (Figs. 7/9)
duration: 14.0
controller: !Wbc {}
gripper: {frame: I}
contact_estimation: {}
locomotion: {gait: stand}
door_opening:
  door: door
  handle_frame: handle
  approach_start: 0.5
  approach_gain: 3.0
  grasp_tolerance: 0.005       # m, and rad below: the measured (low-passed) gripper at the handle
  grasp_angle_tolerance: 0.03
  open_speed: 0.2              # m/s of the handle
  target_angle_deg: 85.0
  walk_start_angle_deg: 3.0
  walk_speed: 0.2
  walk_distance: 1.5
scene_objects:
  - name: door
    file: door.sdf
    xyz: [1.05, 0.2, 0.0]      # the doorway's middle, on the floor; the door opens towards +x
    attach: world
    grasp: true
    grasp_frame: handle
    grasp_engage_distance: 0.01
    grasp_engage_angle: 0.1
    door: {width: 1.0, hinge: left, hinge_stiffness: 12.0, hinge_damping: 3.0, handle_height: 0.85,
           handle_stiffness: 1.5, unlock_angle_deg: 25.0}
outputs:
  camera_position: [-0.6, -2.4, 1.9]
  camera_target: [0.9, 0.1, 0.5]
