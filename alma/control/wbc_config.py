"""Typed configuration of the whole-body controller (the `!Wbc` controller of a scenario).

The hierarchy is data: `levels` lists task names from the highest priority down, so a user
moves a task to another level by editing YAML. Gains and weights are per task. The defaults
are Table I of the paper.
"""

import typing
from dataclasses import dataclass, field

TASK_NAMES = (
    "eom",  # floating-base equations of motion (6 rows)
    "torque_limits",  # |M_j u̇ + h_j − J_sjᵀλ| ≤ τ_max
    "friction_cone",  # linearised pyramid + minimum normal force, per stance foot
    "no_contact_motion",  # J_c u̇ = −J̇_c u (stance feet, and the gripper in contact)
    "com_xy",  # COM horizontal motion tracking
    "torso_height",  # base height tracking
    "torso_orientation",  # torso angular motion tracking (SO(3) PD)
    "swing_foot",  # swing-foot linear motion tracking
    "torso_adaptation",  # torso orientation adaptation, eq. (3)
    "gripper_motion",  # gripper spatial motion tracking, eq. (2)  (*)
    "gripper_wrench",  # gripper contact wrench S_G λ = w_ref        (*)
    "singularity_damping",  # damp singular limbs along their floored directions (IV-C)
    "joint_damping",  # free limbs: u̇_j = K_p(q_j,0 − q_j) − K_d q̇_j, weak (not in Table I)
    "contact_wrench_min",  # ‖λ‖ → min
    "joint_speed_limits",  # |q̇_j + q̈_j Δt| ≤ f·v_lim (the description's speed limits)
)


@dataclass
class TaskGains:
    """PD gains (ẍ_ref = ẍ_des + Kd(ẋ_des − ẋ) + Kp(x_des − x)) and the weight inside a level.

    kp, kd: one value for all rows of the task, or one per row.
    """

    weight: float = 1.0
    kp: list[float] = field(default_factory=lambda: [0.0])
    kd: list[float] = field(default_factory=lambda: [0.0])


def _default_gains() -> dict[str, TaskGains]:
    return {
        # Inside level 2 the balance tasks weigh more: when the gripper asks for the
        # impossible (a target out of reach) the compromise must not pull the COM away.
        "com_xy": TaskGains(20.0, [80.0], [18.0]),
        "torso_height": TaskGains(5.0, [150.0], [25.0]),
        "torso_orientation": TaskGains(1.0, [150.0], [25.0]),
        "swing_foot": TaskGains(1.0, [400.0], [40.0]),
        "torso_adaptation": TaskGains(0.3, [0.25], [5.0]),  # kp: shoulder speed (m/s), kd: eq. (3)
        "gripper_motion": TaskGains(
            1.0, [300.0, 300.0, 300.0, 400.0, 400.0, 400.0], [35.0, 35.0, 35.0, 40.0, 40.0, 40.0]
        ),
        "gripper_wrench": TaskGains(1.0, [0.0], [0.0]),
        # Not in Table I: a joint-space damper of the free limbs at the lowest level, for the
        # motion the tasks above leave free (a redundant arm's self-motion).
        "joint_damping": TaskGains(1e-2, [0.0], [3.0]),
        "singularity_damping": TaskGains(1.0, [0.0], [10.0]),
        "contact_wrench_min": TaskGains(1e-4, [0.0], [0.0]),
    }


def _default_levels() -> list[list[str]]:
    return [
        ["eom", "torque_limits", "joint_speed_limits", "friction_cone", "no_contact_motion"],
        [
            "com_xy",
            "torso_height",
            "torso_orientation",
            "swing_foot",
            "torso_adaptation",
            "gripper_motion",
            "gripper_wrench",
            "singularity_damping",
        ],
        ["joint_damping", "contact_wrench_min"],
    ]


@dataclass
class PayloadCompensation:
    """An unmodelled gripper payload identified from the arm's measured joint torques, its weight
    then carried as a known external wrench (`alma.estimation.payload`). Identification runs in
    gripper motion mode from the start until `until_s` (1e9: always), then the estimate is held."""

    enabled: bool = True
    until_s: float = 2.0
    observer_gain: float = 25.0  # K_O (1/s) of the arm's momentum observer (low: velocity noise)
    time_constant_s: float = 0.15  # low-pass of m̂ and ĉ
    max_mass_kg: float = 6.0
    max_offset_m: float = 0.3  # |ĉ| bound (gripper frame)

    def problems(self, prefix: str = "controller.payload") -> list[tuple[str, str]]:
        """(field, why) for each parameter out of its range."""
        out = []
        for name in ("observer_gain", "time_constant_s", "max_mass_kg", "max_offset_m"):
            if not getattr(self, name) > 0:
                out.append((f"{prefix}.{name}", f"must be > 0, got {getattr(self, name)}"))
        if not self.until_s >= 0:
            out.append((f"{prefix}.until_s", f"must be >= 0 s, got {self.until_s}"))
        return out


@dataclass
class Wbc:
    """Whole-body controller by hierarchical optimization over ξ = [u̇; λ] (Sec. IV)."""

    rate_hz: float = 400.0
    # The tick's implementation: "native" (the compiled core, alma._native) or "python" (the
    # reference, alma.control.wbc); both keep the same named memory in the Context
    backend: str = "native"
    solver: str = (
        "daqp"  # or "quadprog" (Goldfarb–Idnani; can loop forever on degenerate rows, quadprog#32)
    )
    levels: list[list[str]] = field(default_factory=_default_levels)
    gains: dict[str, TaskGains] = field(default_factory=_default_gains)
    friction_coefficient: float = 0.6  # the controller's μ (not told the ground's)
    inner_pyramid: bool = True  # μ/√2 faces: the pyramid inside the true cone
    min_normal_force: float = 5.0  # N, per stance foot
    sigma_min: float = 0.05  # singular value floor of limb Jacobians (Sec. IV-C)
    torque_clamp: bool = True  # last resort: clamp τ_d to the limits (counted)
    # The `joint_speed_limits` task keeps |q̇_j + q̈_j Δt| ≤ this fraction of the description's
    # v_lim (Δt = 1/rate_hz): the margin covers the plant's motion between ticks and noise.
    joint_speed_limit_fraction: float = 0.9
    regularization: float = 1e-8
    gripper_mode: str = "motion"  # initial mode: "motion" or "wrench"
    torso_adaptation: bool = False  # eq. (3) on (it is in `levels`; reaching scenarios enable it)
    # Eq. (3)'s ω_z = c·ω_x. None (the default): the minimum-norm ω of ω × r_BS = v_S,des keeps
    # its own ω_z, which is c = −x_S/z_S for a shoulder on the base's sagittal plane (the yaw
    # that moves the shoulder as the roll does). A number replaces ω_z by c·ω_x.
    adaptation_yaw_ratio: typing.Optional[float] = None
    # The degradation ladder (wbc.py). Beyond this base tilt (rad) the robot is falling: the
    # safe damped output (the fallback) replaces the solution, and says so. A joint beyond
    # `abort_joint_speed` (rad/s) is counted (`abort_speed_spikes`: its ticks, once it is back
    # under), never acted on alone; `abort_after_ticks` is kept for old scenarios (unused).
    abort_joint_speed: float = 25.0
    abort_after_ticks: int = 3
    abort_tilt: float = 1.2
    # A highest-level solver error holds the last command; lasting more ticks than this, the
    # fallback engages.
    solver_error_ticks: int = 3
    # The arm yields (rung b): after a tick with an arm joint on its speed or torque limit and
    # the gripper task's residual beyond `arm_yield_residual` (its ‖A ξ − b‖, m/s² and rad/s²;
    # 20: ~5–7 cm of position error at the default gains), the gripper's reference is relaxed
    # toward where the gripper is, to within `arm_yield_error_m` / `arm_yield_error_rad` of it.
    arm_yield_residual: float = 20.0
    arm_yield_error_m: float = 0.05
    arm_yield_error_rad: float = 0.5
    # A wrong model (robustness studies): every body's mass in the controller's model is
    # scaled by 1 + U(−e, e), drawn from `model_mass_seed`. The simulated robot is unchanged.
    model_mass_error: float = 0.0
    model_mass_seed: int = 0
    payload: PayloadCompensation = field(default_factory=PayloadCompensation)

    def problems(self, prefix: str = "controller") -> list[tuple[str, str]]:
        """(field, why) for each parameter out of its range."""
        out = []
        if self.backend not in BACKENDS:
            why = f"must be one of {', '.join(BACKENDS)}, got {self.backend!r}"
            out.append((f"{prefix}.backend", why))
        f = self.joint_speed_limit_fraction
        if not 0.0 < f <= 1.0:
            why = f"must be in (0, 1], got {f}"
            out.append((f"{prefix}.joint_speed_limit_fraction", why))
        return out + self.payload.problems(f"{prefix}.payload")


BACKENDS = ("native", "python")
