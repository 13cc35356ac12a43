"""Typed configuration of the locomotion planner (a scenario's `locomotion:`)."""

import dataclasses
import typing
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
class GaitParameters:
    """Per-gait planning parameters; a field left out (None) takes `GAIT_DEFAULTS`, else the
    gait pattern's default (`gait.DEFAULT_GAIT_PARAMETERS`) or the locomotion-wide setting."""

    cycle_time: typing.Optional[float] = None  # s
    duty_factor: typing.Optional[float] = None  # stance fraction of the cycle, in (0, 1]
    # Full support [s] between the switch to this gait and its first lift-off (the schedule's
    # lead-in): time for the COM plan to build up the motion the gait needs from a standing
    # start or from another gait (a pace's lateral sway, a pronk's push-off).
    lead_in: typing.Optional[float] = None
    # Inverted-pendulum foothold feedback gain (default: the locomotion's `foothold_feedback_gain`)
    # on the measured minus the commanded velocity.
    foothold_feedback_gain: typing.Optional[float] = None
    # The velocity that feedback acts on: False, the measured COM velocity; True, its mean over the
    # last gait cycle (the COM displacement over one cycle time). A pace sways by +-0.4 m/s
    # laterally: feedback on the measured velocity throws its footholds about and it falls.
    feedback_on_cycle_mean: typing.Optional[bool] = None
    # Vertical foot speed [m/s] at lift-off (up) and touchdown (down) of the swing splines
    # (default 0): with flight phases the feet must leave and reach the ground decidedly.
    swing_liftoff_speed: typing.Optional[float] = None
    swing_touchdown_speed: typing.Optional[float] = None


# Planning defaults per gait, found with the closed-loop scenarios `trot`, `push_recovery`, `pace`,
# `running_trot`, `pronk` (tests/test_locomotion.py, tests/test_gaits.py). A trot started from
# stand without a lead-in has infeasible start-up COM plans (planned ZMP outside the first
# diagonal): 0.3 s of full support lets the plan shift the COM first.
GAIT_DEFAULTS: dict[str, GaitParameters] = {
    "trot": GaitParameters(lead_in=0.3),
    "pace": GaitParameters(lead_in=0.4, feedback_on_cycle_mean=True),
    "running_trot": GaitParameters(lead_in=0.5, swing_liftoff_speed=0.5, swing_touchdown_speed=0.5),
    "pronk": GaitParameters(lead_in=0.3, swing_liftoff_speed=0.5, swing_touchdown_speed=0.5),
}


def resolve_gait_parameters(config: "Locomotion", name: str) -> GaitParameters:
    """The effective parameters of gait `name`: the config's, then `GAIT_DEFAULTS`, then the
    locomotion-wide values (cycle time / duty factor stay None: the pattern's defaults)."""
    own = config.gaits.get(name, GaitParameters())
    base = GAIT_DEFAULTS.get(name, GaitParameters())
    out = GaitParameters(
        **{
            f.name: getattr(own, f.name)
            if getattr(own, f.name) is not None
            else getattr(base, f.name)
            for f in dataclasses.fields(GaitParameters)
        }
    )
    if out.lead_in is None:
        out.lead_in = 0.0
    if out.foothold_feedback_gain is None:
        out.foothold_feedback_gain = config.foothold_feedback_gain
    for key in ("swing_liftoff_speed", "swing_touchdown_speed"):
        if getattr(out, key) is None:
            setattr(out, key, 0.0)
    if out.feedback_on_cycle_mean is None:
        out.feedback_on_cycle_mean = False
    return out


@dataclass
class EarlyTouchdown:
    """Early touchdown detection (`touchdown.py`): a swing foot that meets the ground before its
    planned touchdown is switched to stance in the schedule, and the planner re-plans. Evidence
    comes only from what the controller measures (`estimated_state`, `measured_joint_torques`):
    the foot's estimated vertical contact force, corroborated by the foot kinematics (it stopped
    following its descending reference). Gated to the descending half of the swing and to swings
    with at least `min_remaining` s left (the schedule's own touchdown takes the rest)."""

    enabled: bool = True
    min_phase: float = 0.5  # swing progress in [0, 1] before which no contact is believed
    # s: a contact closer than this to the planned touchdown is not "early": on flat ground the
    # unloaded foot touches ~12 ms before the planned instant (it is aimed at the loaded stance
    # feet's height, a few mm of contact penetration lower), up to ~22 ms with sensor noise
    min_remaining: float = 0.03
    force_threshold: float = 40.0  # N, estimated upward force on the foot
    # m/s: the foot's vertical velocity exceeds its reference's by this much -- it stopped
    # descending (or bounced): the kinematic corroboration of a force, robust to force noise
    stall_speed: float = 0.3
    # Without torque measurements (the port unconnected), stalling counts as contact if the foot
    # is within `height_tolerance` of the stance ground or `track_tolerance` above its reference.
    height_tolerance: float = 0.01  # m
    track_tolerance: float = 0.01  # m
    confirm_ticks: int = 2  # consecutive ticks with evidence
    observer_gain: float = 100.0  # 1/s, bandwidth of the momentum observer of the foot forces


@dataclass
class ReachLimit:
    """A base that knows the arm's reach (`reach_governor.ReachGovernor`, issue 17): while the
    gripper is held in I, the commanded base velocity is scaled down so that the shoulder S stays
    within [inner_reach + margin, L − margin] of the held pose's wrist centre W (the workspace
    model of `reach_limit.py`; L, the stretched arm, comes from the robot model)."""

    margin: float = 0.08  # m inside the arm's outer and inner reach
    inner_reach: float = 0.20  # m, |SW| with the elbow folded (and the base in the way)
    horizon: float = 1.0  # s: the base's predicted motion; it nears a bound with this time constant
    rise_time: float = 0.5  # s for the scale to come back from 0 to 1 (it falls at once)


@dataclass
class Locomotion:
    """Gait schedule -> footholds -> receding-horizon ZMP COM plan -> swing legs (Sec. III)."""

    rate_hz: float = 400.0  # schedule and reference update
    com_replan_hz: float = 50.0  # COM re-planning (and at every touchdown)
    gait: str = "stand"  # the initial gait
    commands: list[VelocityCommand] = field(default_factory=list)
    swing_apex_height: float = 0.08  # m above the higher of lift-off and target
    swing_retarget_min_remaining: float = 0.05  # s: no foothold updates in the last part of a swing
    reach_half_extent: list[float] = field(
        default_factory=lambda: [0.15, 0.12]
    )  # m, around the hip
    foothold_feedback_gain: float = 1.0  # inverted-pendulum feedback on the velocity error
    com_horizon: float = 1.2  # s
    zmp_margin: float = 0.02  # m inside the support polygons
    com_velocity_weight: float = 1.0
    solver: str = "quadprog"
    gripper_follows_base: bool = True  # hold the gripper's initial pose in the base frame
    gaits: dict[str, GaitParameters] = field(default_factory=dict)  # per-gait overrides, by name
    # Numeric COM planner parameters (`com_planner.ComPlannerParams` fields) overriding its
    # defaults, e.g. {w_height: 100}. "height_mode" is chosen by the gaits (free with flight).
    com_planner: dict[str, float] = field(default_factory=dict)
    early_touchdown: EarlyTouchdown = field(default_factory=EarlyTouchdown)
    # None: the commands pass unchanged. Set: the base slows and stops where the arm, holding the
    # gripper in I, would run out of reach (`reach_limited_s` in the metrics).
    reach_limit: typing.Optional[ReachLimit] = None
