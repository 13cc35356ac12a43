# Pushes on the base while trotting in place: 0.15 s impulses from the front, the side and
# behind (world frame). The COM plan restarts from the measured state at every re-plan, so
# the robot steps to catch itself.
name: push_recovery
description: Trot in place; 0.15 s pushes on the base from the front, side and back
duration: 10.0
controller: !Wbc {}
locomotion:
  gait: trot
  commands:
    - {t: 0.0, vx: 0.0}
pushes:
  - {t: 2.0, duration: 0.15, force: [-150.0, 0.0, 0.0]}   # from the front
  - {t: 4.5, duration: 0.15, force: [0.0, 150.0, 0.0]}    # from the right side
  - {t: 7.0, duration: 0.15, force: [150.0, 0.0, 0.0]}    # from behind
outputs:
  camera_position: [1.8, -2.2, 1.2]
  camera_target: [0.0, 0.2, 0.35]
