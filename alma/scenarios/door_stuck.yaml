# The door of `door` with a handle too stiff for the planned unlock wrench (Sec. V-C's unlock,
# Fig. 9): 4 N·m/rad instead of 1.5 (preloaded at rest by 1.6 N·m), so the planned 25 N down
# (1.75 N·m) turns it by a few degrees (4° at most) of the 25° the latch needs (48 N would).
# The behaviour sees no unlock in its measured gripper within `unlock_timeout` (3 s here, 5 s by
# default: a shorter run for the test suite) and ends in DOOR_STUCK: the gripper goes back to
# motion mode and lets the handle spring back to its rest pose, and the robot stands (never
# falls). `python -m experiments.door --scenario door_stuck`.
name: door_stuck
description: A door whose handle is too stiff to unlock ends in DOOR_STUCK, the robot standing
duration: 8.0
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
  unlock_timeout: 3.0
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
           handle_stiffness: 4.0, unlock_angle_deg: 25.0}
outputs:
  camera_position: [-0.6, -2.4, 1.9]
  camera_target: [0.9, 0.1, 0.5]
