# Whole-body control while standing: torso height and orientation sinusoids, and the COM
# swept in a Lissajous figure out to 5 cm from the support polygon's edges.
name: wbc_stand
description: WBC standing - torso height/orientation sinusoids, COM shifts near the support polygon edge
duration: 12.0
controller: !Wbc {}
references:
  com:
    - {amplitude: [0.17, 0.13, 0.0], frequency_hz: 0.2, phase_deg: [0, 90, 0], ramp_s: 2.0}
  torso_height:
    - {amplitude: [0.05], frequency_hz: 0.35, ramp_s: 1.0}
  torso_rpy:
    - {amplitude: [0.12, 0.12, 0.2], frequency_hz: 0.3, phase_deg: [0, 60, 120], ramp_s: 1.0}
