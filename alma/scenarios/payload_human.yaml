# Carrying a box together with a human (Sec. V-B, Fig. 6). The robot holds a 3.3 kg box
# (models/box.sdf; `mass_kg` changes it) that its controller knows nothing about; the gripper
# reference is held in the base frame B. A simulated human holds the box's far end up and walks
# the `human.path` (m, world x-y offsets from where it holds the box), pulling it through a
# spring-damper arm. The robot estimates the force on its gripper from its joint torques; a
# horizontal force above the threshold makes it trot in that direction (force_walking). The
# grip slips if it has to transmit more than `grip_force_limit`: the box then drops.
name: payload_human
description: Carry an unmodelled 3.3 kg box with a human who pulls it along a path; the robot walks where pulled (Fig. 6)
duration: 16.0
controller: !Wbc {}
gripper: {frame: B}
contact_estimation: {}
locomotion: {gait: stand}
force_walking:
  threshold: 9.0               # N: walking starts above this horizontal force
  deadband: 5.0                # N: no speed asked below this
  gain: 0.04                   # (m/s)/N
  max_speed: 0.3               # m/s
  timeout: 1.5                 # s at rest before standing again
scene_objects:
  # held by its long side: the box's centre 10 cm ahead of the gripper frame G (along its x)
  - {name: box, file: box.sdf, relative_to: gripper, xyz: [0.1, 0.0, 0.0], rpy_deg: [0, 0, 90], attach: free,
     grasp: true, grip_force_limit: 120.0, mass_kg: 3.3}
human:
  object: box
  grip_point: [0.0, -0.1, 0.0]   # the box's far side (box frame)
  stiffness: 200.0              # N/m, horizontal: the pull
  damping: 30.0
  max_force: 60.0
  support_stiffness: 400.0      # N/m: the human holds its end up (the box is carried together)
  path:
    - {t: 2.0, xy: [0.0, 0.0]}
    - {t: 8.0, xy: [1.0, 0.0]}
    - {t: 13.0, xy: [1.0, 0.8]}
outputs:
  camera_position: [0.2, -2.6, 1.8]
  camera_target: [1.0, 0.3, 0.5]
