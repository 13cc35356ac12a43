# The gripper tracks a world-frame trajectory while the robot stands: a 10 cm-radius circle
# in the y-z plane (4 s a lap, two laps), then an orientation sweep about all three axes.
name: gripper_circle
description: WBC standing - gripper traces a 10 cm circle, then an orientation sweep (world frame)
duration: 17.0
controller: !Wbc {}
references:
  gripper_position:
    # y = 0.1 sin(ωτ), z = 0.1 (cos(ωτ) − 1): a circle through the initial gripper position.
    - {amplitude: [0.0, 0.1, 0.1], frequency_hz: 0.25, phase_deg: [0, 0, 90], t_start: 0.5, t_end: 8.5, ramp_s: 1.0, ramp_out_s: 1.0}
    - {amplitude: [0.0, 0.0, -0.1], frequency_hz: 0.0, phase_deg: [0, 0, 90], t_start: 0.5, t_end: 8.5, ramp_s: 1.0, ramp_out_s: 1.0}
  gripper_rpy:
    - {amplitude: [0.3, 0.3, 0.3], frequency_hz: 0.2, phase_deg: [0, 120, 240], t_start: 9.0, t_end: 17.0, ramp_s: 1.5, ramp_out_s: 1.5}
