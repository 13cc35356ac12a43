# Early touchdown on a step: trotting forward at 0.3 m/s onto a 4 cm slab the planner does not
# know about (`models/step.sdf`, its edge 0.2 m ahead of the front feet). Each swing plans its
# touchdown on the ground the stance feet stand on; a foot coming down on the slab meets it early.
# The planner detects that from the measured state and joint torques (estimated foot force,
# foot height and tracking: `planning/touchdown.py`), switches the leg to stance in the gait
# schedule and re-plans on the new support. First the front feet climb, then the hind feet.
name: trot_step_up
description: Trot at 0.3 m/s onto an unseen 4 cm step (early touchdown detection)
duration: 7.0
controller: !Wbc {}
locomotion:
  gait: trot
  commands:
    - {t: 0.0, vx: 0.0}
    - {t: 1.0, vx: 0.3}
scene_objects:
  - name: step
    file: step.sdf
    xyz: [1.57, 0.0, 0.02]
    attach: world
outputs:
  camera_position: [1.2, -2.6, 1.2]
  camera_target: [1.0, 0.0, 0.3]
