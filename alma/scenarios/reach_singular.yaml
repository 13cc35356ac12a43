# A target beyond the arm's reach (0.5 m further forward and 0.3 m higher than the start):
# the arm stretches into its singular, fully extended configuration and must stay calm —
# the singular values of the limb Jacobians are floored at σ_min (Sec. IV-C).
name: reach_singular
description: WBC standing - gripper target beyond the arm's reach (singularity robustness)
duration: 8.0
controller: !Wbc {}
references:
  gripper_waypoints:
    - {t: 0.0, xyz: [0.0, 0.0, 0.0]}
    - {t: 3.0, xyz: [0.5, 0.0, 0.3]}
    - {t: 8.0, xyz: [0.5, 0.0, 0.3]}
