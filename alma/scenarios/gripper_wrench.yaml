# The gripper holds a rigid handle (welded to the world at the gripper's initial pose, the
# gripper welded to it by a weld constraint) and the WBC commands contact wrenches λ_G.
# Tracking is judged by the handle's weld reaction in the plant, not the controller's λ*.
name: gripper_wrench
description: WBC standing - gripper welded to a fixed handle tracks commanded contact wrenches
duration: 8.0
controller: !Wbc {}
scene_objects:
  - {name: handle, file: handle.sdf, relative_to: gripper, attach: world, grasp: true}
references:
  # λ_G = [moment; force] the handle exerts on the gripper, world frame, at G.
  gripper_phases:
    - {t: 0.0, mode: wrench, gripper_contact: true, wrench: [0, 0, 0, 0, 0, 0]}
    - {t: 1.0, mode: wrench, gripper_contact: true, wrench: [0, 0, 0, -30, 0, 0]}
    - {t: 2.5, mode: wrench, gripper_contact: true, wrench: [0, 0, 0, 0, 25, 0]}
    - {t: 4.0, mode: wrench, gripper_contact: true, wrench: [0, 0, 0, 0, 0, 40]}
    - {t: 5.5, mode: wrench, gripper_contact: true, wrench: [2, 0, 3, 20, -15, -20]}
    - {t: 7.0, mode: wrench, gripper_contact: true, wrench: [0, 0, 0, 0, 0, 0]}
