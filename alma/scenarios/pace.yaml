# Pace (lateral pairs LF+LH / RF+RH swing together) at its natural speed, 0.5 m/s, then a stop.
# The pace's lines of support are the *edges* of the 4-foot polygon, so the COM must sway about
# +-4 cm laterally, planned from a 0.4 s full-support lead-in (the planner's pace defaults:
# `planning/config.py` GAIT_DEFAULTS; the ZMP margin of a 4-foot phase is reduced where it would
# cut that polygon off from the neighbouring line, `locomotion._with_margins`).
name: pace
description: Pace at 0.5 m/s forward, then stop pacing in place (locomotion planner + WBC)
duration: 10.0
controller: !Wbc {}
locomotion:
  gait: pace
  commands:
    - {t: 0.0, vx: 0.0}
    - {t: 1.0, vx: 0.25}
    - {t: 2.0, vx: 0.5}
    - {t: 7.0, vx: 0.0}
outputs:
  camera_position: [1.6, -3.6, 1.8]
  camera_target: [1.5, 0.0, 0.3]
