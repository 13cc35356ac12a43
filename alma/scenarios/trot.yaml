# Trotting under base-velocity commands (Sec. III): the gait schedule, the foothold QP on the
# whole-body COM, the receding-horizon ZMP COM plan and the swing legs feed the WBC.
# 0.5 m/s forward, then 0.3 m/s sideways, then 0.5 rad/s yaw, then a combination.
name: trot
description: Trot at 0.5 m/s forward, 0.3 m/s sideways, 0.5 rad/s yaw, then combined (locomotion planner + WBC)
duration: 20.0
controller: !Wbc {}
locomotion:
  gait: trot
  commands:
    - {t: 0.0, vx: 0.0}
    - {t: 1.0, vx: 0.25}
    - {t: 2.0, vx: 0.5}
    - {t: 7.0, vx: 0.0, vy: 0.3}
    - {t: 11.0, vx: 0.0, vy: 0.0, yaw_rate: 0.5}
    - {t: 15.0, vx: 0.3, vy: 0.1, yaw_rate: 0.3}
    - {t: 19.0, vx: 0.0, vy: 0.0, yaw_rate: 0.0}
outputs:
  camera_position: [1.6, -3.6, 1.8]
  camera_target: [1.0, 0.2, 0.3]
