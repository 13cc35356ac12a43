# A 3 kg payload welded to the gripper; the controller's model does not know about it.
# The WBC keeps the robot standing and the gripper near its pose (its error grows with the
# unmodelled weight).
name: payload_stand
description: WBC standing with an unmodelled 3 kg payload welded to the gripper
duration: 8.0
controller: !Wbc {}
scene_objects:
  - {name: payload, file: payload_3kg.sdf, relative_to: gripper, xyz: [0.07, 0.0, 0.0], attach: gripper}
