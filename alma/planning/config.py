"""Typed configuration of the locomotion planner (a scenario's `locomotion:`)."""

from dataclasses import dataclass, field


@dataclass
class VelocityCommand:
    """From time t on: the commanded base velocity (base-yaw frame) and, if given, the gait."""

    t: float = 0.0
    vx: float = 0.0  # m/s, forward
    vy: float = 0.0  # m/s, left
    yaw_rate: float = 0.0  # rad/s
    gait: str = ""  # "" keeps the current gait; else one of gait.standard_gaits()


@dataclass
class Locomotion:
    """Gait schedule -> footholds -> receding-horizon ZMP COM plan -> swing legs (Sec. III)."""

    rate_hz: float = 400.0  # schedule and reference update
    com_replan_hz: float = 50.0  # COM re-planning (and at every touchdown)
    gait: str = "stand"  # the initial gait
    commands: list[VelocityCommand] = field(default_factory=list)
    swing_apex_height: float = 0.08  # m above the higher of lift-off and target
    swing_retarget_min_remaining: float = 0.05  # s: no foothold updates in the last part of a swing
    reach_half_extent: list[float] = field(default_factory=lambda: [0.15, 0.12])  # m, around the hip
    foothold_feedback_gain: float = 1.0  # inverted-pendulum feedback on the velocity error
    com_horizon: float = 1.2  # s
    zmp_margin: float = 0.02  # m inside the support polygons
    com_velocity_weight: float = 1.0
    solver: str = "quadprog"
    gripper_follows_base: bool = True  # hold the gripper's initial pose in the base frame
