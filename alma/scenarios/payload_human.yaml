# Picking up a box with a human, carrying it together and putting it down (Sec. V-B, Fig. 6).
# A 3.3 kg box (models/box.sdf; `mass_kg` changes it) rests on a low table (models/table.sdf,
# top at 0.4 m) in front of the robot; its controller knows nothing of its mass. `box_delivery`
# servoes the open gripper onto the box's grasp frame (in the simulator the closing gripper
# pulls itself on within 1 cm and 0.1 rad, then a weld holds it) and lifts it by 25 cm; the
# simulated human (`human:`) lifts the far end at the same time, carrying half the weight with
# a human arm's stiffness (alma/station/sim/human.py), then walks `human.path` pulling it. The
# robot estimates the force on its gripper from its joint torques and trots where it is pulled
# (force_walking); when the pull has stopped it puts the box down at `place_position` on the
# second table and opens the gripper (the station's `gripper_command`). The WBC's payload
# identification (`controller.payload`, on for the whole run) finds what the gripper carries.
# The grip slips if it has to transmit more than `grip_force_limit`: the box then drops.
name: payload_human
description: Pick up a box with a human, carry it where the human pulls, put it down on a table (Fig. 6)
duration: 22.0
controller: !Wbc
  payload: {until_s: 1.0e9}
gripper: {frame: I}
contact_estimation: {}
locomotion: {gait: stand}
force_walking:
  threshold: 9.0               # N: walking starts above this horizontal force
  deadband: 5.0                # N: no speed asked below this
  gain: 0.04                   # (m/s)/N
  max_speed: 0.3               # m/s
  timeout: 1.5                 # s at rest before standing again
box_delivery:
  box: box
  grasp_frame: grasp
  place_position: [1.7, 1.0, 0.5]   # where the grasp frame goes: on the second table
  approach_start: 0.5
  lift_height: 0.25
  lift_duration: 2.0
scene_objects:
  - {name: table, file: table.sdf, xyz: [1.0, 0.0, 0.0], attach: world}
  - {name: target_table, file: table.sdf, xyz: [1.8, 1.0, 0.0], attach: world}
  # on the table, its long side along y; the grasp frame (the middle of the near side) at
  # x = 0.9, z = 0.5
  - {name: box, file: box.sdf, xyz: [1.0, 0.0, 0.5], rpy_deg: [0, 0, 90], attach: free,
     grasp: true, grasp_frame: grasp, grasp_engage_distance: 0.01, grasp_engage_angle: 0.1,
     grip_force_limit: 120.0, mass_kg: 3.3}
human:
  object: box
  grip_point: [0.0, -0.1, 0.0]   # the box's far side (box frame)
  stiffness: 200.0              # N/m, horizontal: the pull
  damping: 30.0
  max_force: 60.0
  # Lifting together: the far end rises with the robot's by 25 cm over 2 s; the human takes
  # half the weight, with a relaxed human arm's endpoint stiffness (a few hundred N/m:
  # Mussa-Ivaldi et al. 1985), too soft to hold its end up alone.
  lift_height: 0.25
  lift_duration: 2.0
  share: 0.5
  support_stiffness: 300.0      # N/m
  support_damping: 30.0
  path:
    - {t: 7.0, xy: [0.0, 0.0]}
    - {t: 11.0, xy: [0.0, 1.0]}
    - {t: 14.0, xy: [0.8, 1.0]}
outputs:
  camera_position: [0.4, -2.4, 1.9]
  camera_target: [1.2, 0.5, 0.5]
