# Pronk: all four legs together, a full flight phase every cycle; in place, then forward.
# Cycle 0.5 s, duty factor 0.7 (0.15 s of planned flight). Free-height COM plan; a 0.3 s
# full-support lead-in gives the first push-off (without it the robot starts with a flight
# from rest and drops).
name: pronk
description: Pronk in place, then forward at 0.3 m/s, then in place (free-height COM plan + WBC)
duration: 9.0
controller: !Wbc {}
locomotion:
  gait: pronk
  gaits:
    pronk: {cycle_time: 0.5, duty_factor: 0.7}
  com_planner: {w_height: 100.0}
  commands:
    - {t: 0.0, vx: 0.0}
    - {t: 3.0, vx: 0.3}
    - {t: 7.0, vx: 0.0}
outputs:
  camera_position: [1.6, -3.0, 1.4]
  camera_target: [0.6, 0.0, 0.3]
