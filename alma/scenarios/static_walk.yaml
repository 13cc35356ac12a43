# Static walk (one leg in swing at a time, always three legs down) at its natural speed.
name: static_walk
description: Static walk at 0.2 m/s forward, then 0.1 m/s sideways (locomotion planner + WBC)
duration: 12.0
controller: !Wbc {}
locomotion:
  gait: static_walk
  commands:
    - {t: 0.0, vx: 0.0}
    - {t: 1.0, vx: 0.2}
    - {t: 8.0, vx: 0.0, vy: 0.1}
outputs:
  camera_position: [1.6, -3.6, 1.8]
  camera_target: [1.0, 0.2, 0.3]
