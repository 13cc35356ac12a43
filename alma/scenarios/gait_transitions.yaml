# Gait transitions while moving: stand -> trot -> pace -> trot -> stand -> pace -> stand, at
# 0.3 m/s (0.2 m/s for the second pace). The schedule switches at safe instants (GaitSchedule:
# all feet down, at the old gait's cycle start), then holds full support for the new gait's
# lead-in (trot 0.3 s here, pace 0.4 s) while the COM plan prepares the new gait's supports.
name: gait_transitions
description: stand -> trot -> pace -> trot -> stand -> pace -> stand while walking at 0.2-0.3 m/s
duration: 16.0
controller: !Wbc {}
locomotion:
  gait: stand
  gaits:
    trot: {lead_in: 0.3}
  commands:
    - {t: 0.0, vx: 0.0}
    - {t: 1.0, vx: 0.3, gait: trot}
    - {t: 4.0, vx: 0.3, gait: pace}
    - {t: 7.0, vx: 0.3, gait: trot}
    - {t: 10.0, vx: 0.0, gait: stand}
    - {t: 11.5, vx: 0.2, gait: pace}
    - {t: 14.5, vx: 0.0, gait: stand}
outputs:
  camera_position: [1.6, -3.6, 1.8]
  camera_target: [1.6, 0.0, 0.3]
