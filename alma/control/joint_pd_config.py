"""The `JointPd` controller's scenario block (`controller: !JointPd {...}`): pure data, beside
`joint_pd.py`, as `wbc_config.py` is beside the WBC."""

# No `from __future__ import annotations`: yaml_load_typed reads these field types at runtime.

from dataclasses import dataclass


@dataclass
class JointPd:
    """Joint-space PD about the nominal pose + gravity compensation through the stance feet.

    τ = Kp (q_j* − q_j) − Kd q̇_j + τ_g,  τ_g = g_j − J_c,jᵀ λ_g,  J_c,bᵀ λ_g = g_b (min-norm λ_g).
    Leg gains are given directly (the legs carry the body); arm gains follow from a natural
    frequency and damping ratio on each joint's own inertia M_ii at the nominal pose
    (Kp = M_ii ω², Kd = 2ζω M_ii), which keeps the light wrist stable at the sample rate.
    """

    rate_hz: float = 400.0
    kp_leg: float = 300.0
    kd_leg: float = 8.0
    arm_frequency_hz: float = 6.0
    arm_damping_ratio: float = 0.9
    gravity_compensation: bool = True
