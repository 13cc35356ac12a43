# Running trot: diagonal pairs with full flight phases between their stances: duty factor
# 0.38 < 0.5, cycle 0.6 s, so 0.228 s stance per pair and 0.072 s of planned flight after each
# (24 % of the time).
# The COM plan has a free height (ballistic flight, push-off in stance), the torso height follows
# it; the swing feet leave and reach the ground at 0.5 m/s (GAIT_DEFAULTS) so the planned flight
# is not lost to feet creeping along the ground.
name: running_trot
description: Running trot with flight phases at 0.3 then 0.6 m/s (free-height COM plan + WBC)
duration: 8.0
controller: !Wbc {}
locomotion:
  gait: running_trot
  gaits:
    running_trot: {cycle_time: 0.6, duty_factor: 0.38}
  com_planner: {w_height: 100.0}   # keep the bouncing COM near its nominal height (knee torques)
  commands:
    - {t: 0.0, vx: 0.0}
    - {t: 1.0, vx: 0.3}
    - {t: 2.0, vx: 0.6}
outputs:
  camera_position: [1.6, -3.6, 1.8]
  camera_target: [2.0, 0.0, 0.3]
