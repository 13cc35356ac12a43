"""Trials of a robustness campaign: what is randomized, how it is drawn, what is nominal.

A trial perturbs one shipped scenario with: ground friction μ, an unmodelled payload welded
to the gripper, a push on the base (direction, magnitude, duration, time — hence gait phase),
measurement noise on the state (base orientation and position, joint positions, velocities) and
the joint torques, the IMU's noise and bias levels and draws (with the state estimator in the
loop, `estimation: !Filter`, the controllers read the filter's estimate: the state noise then
only reaches `sim_sensed_state`; the torque noise and the latency still act), actuation latency of whole controller ticks, and per-body mass errors in the
controller side's model (the WBC, its payload identification, the planner and its touchdown
observer, the contact-force estimator: `diagram.controller_mass_scales`). Trial i of a campaign with seed s
is drawn from `default_rng([s, i])` alone, so any trial can be re-run from (s, i).
"""

from dataclasses import asdict, dataclass, field
from functools import lru_cache

import numpy as np

from alma.estimation.estimation_config import Filter
from alma.planning.config import resolve_gait_parameters
from alma.planning.gait import DEFAULT_GAIT_PARAMETERS
from alma.scenario import load_scenario


@dataclass
class Range:
    lo: float
    hi: float

    def draw(self, rng) -> float:
        return float(self.lo if self.hi <= self.lo else rng.uniform(self.lo, self.hi))


@dataclass
class PushMargin:
    """A measured push-recovery margin: the largest impulse (N·s) survived by a push whose force
    points at `force_deg` (world frame, the robot facing +x) at `phase` of the trot cycle."""

    force_deg: float = 180.0
    phase: float = 0.0
    impulse_ns: float = 0.0


# (the README's push-margin grid: from the front = force at 180°, from the right side = 90°,
# from the front-right = 135°; phases 0, 0.25, 0.5, 0.75)
PUSH_MARGINS = tuple(
    PushMargin(d, ph, imp)
    for d, row in (
        (180.0, (67.5, 68.8, 53.8, 68.8)),
        (90.0, (40.0, 43.8, 35.0, 42.5)),
        (135.0, (53.8, 48.8, 27.5, 56.2)),
    )
    for ph, imp in zip((0.0, 0.25, 0.5, 0.75), row)
)


@dataclass
class Envelope:
    """The ranges trials are drawn from (defaults: the issue's), and the nominal sub-envelope
    inside which every trial must succeed."""

    friction: Range = field(default_factory=lambda: Range(0.4, 1.0))
    payload_kg: Range = field(default_factory=lambda: Range(0.0, 5.0))
    push_impulse_ns: Range = field(
        default_factory=lambda: Range(0.0, 60.0)
    )  # N·s (force × duration)
    push_duration_s: Range = field(default_factory=lambda: Range(0.1, 0.2))
    push_time_s: Range = field(default_factory=lambda: Range(1.5, 2.5))  # when (→ gait phase)
    base_angle_noise: Range = field(default_factory=lambda: Range(0.0, 0.005))  # rad
    velocity_noise: Range = field(default_factory=lambda: Range(0.0, 0.05))  # rad/s, m/s
    joint_noise: Range = field(default_factory=lambda: Range(0.0, 0.002))  # rad
    torque_noise: Range = field(default_factory=lambda: Range(0.0, 0.5))  # N·m
    base_position_noise: Range = field(default_factory=lambda: Range(0.0, 0.002))  # m
    # the IMU (`estimation: !Filter`): × the MTi-100's noise densities and × its biases (turn-on
    # and in-run). 3× its accelerometer noise, 180 µg/√Hz, is a consumer MEMS IMU's (Bosch
    # BMI088: 175 µg/√Hz); 3× its turn-on gyro bias, 0.5 °/s at 1σ, a part with no calibration
    imu_noise_scale: Range = field(default_factory=lambda: Range(0.5, 3.0))
    imu_bias_scale: Range = field(default_factory=lambda: Range(0.5, 3.0))
    latency_ticks: list[int] = field(default_factory=lambda: [1, 2])
    mass_error: float = 0.1  # ± relative, per body of the controller's model
    # The nominal envelope (issue 16, item 3), inside which every trial must succeed: μ ≥ 0.5, a
    # payload ≤ 2.5 kg, a push ≤ 80 % of the measured margin for its direction and gait phase,
    # latency ≤ 2 ticks, mass errors ≤ ±10 %, the state estimator in the loop, and the noise
    # levels drawn above (all of them: they are the campaign's).
    nominal_friction_min: float = 0.5
    # 2.5 kg: held 7 cm ahead of the gripper, the Jaco2's wrist (joint 5, 20 N·m) saturates
    # statically at 5.5 kg, the least over the poses of payload_stand, door and reach_ground
    # (the hand level; shoulder and elbow: ≥ 7.3 kg at the nominal pose). 2.5 kg leaves it more
    # than half its torque for the payload's accelerations (a trot's, a push's) and the braking
    # a motion at v_lim asks, the arm's own weight aside.
    nominal_payload_max_kg: float = 2.5
    nominal_push_fraction: float = 0.8  # × the push margin (push_margins below)
    nominal_latency_max_ticks: int = 2
    nominal_mass_error_max: float = 0.1
    nominal_estimator: bool = True  # the state estimator (`estimation: !Filter`) in the loop
    # `python -m experiments.push_margins` (README, push recovery): the largest impulse of a
    # 0.1 s push the trot survives, per direction and phase of the trot cycle (the lower end of
    # each bracket)
    push_margins: list[PushMargin] = field(default_factory=lambda: list(PUSH_MARGINS))

    def push_margin_ns(self, force_deg: float, phase: float | None) -> float:
        """The margin for a push whose force points at `force_deg` (world, the robot facing +x)
        at `phase` of the trot cycle (None: not trotting, the worst phase). The robot is taken as
        left-right symmetric, and a push from behind as its mirror image from the front (the
        margins were measured from the front, the side and the front-right only). Linear in the
        direction between measured ones; between two measured phases the smaller margin."""
        a = float(force_deg) % 360.0
        a = 360.0 - a if a > 180.0 else a  # left-right mirror: now in [0, 180]
        a = 180.0 - a if a < 90.0 else a  # behind -> front: now in [90, 180]
        by_dir: dict[float, dict[float, float]] = {}
        for m in self.push_margins:
            by_dir.setdefault(float(m.force_deg), {})[float(m.phase) % 1.0] = m.impulse_ns

        def at(d):
            cells = by_dir[d]
            if phase is None:
                return min(cells.values())
            ph = sorted(cells)
            p = float(phase) % 1.0
            before = max((x for x in ph if x <= p), default=ph[-1])
            after = min((x for x in ph if x >= p), default=ph[0])
            return min(cells[before], cells[after])

        dirs = sorted(by_dir)
        if a <= dirs[0]:
            return at(dirs[0])
        if a >= dirs[-1]:
            return at(dirs[-1])
        hi = next(i for i, d in enumerate(dirs) if d >= a)
        d0, d1 = dirs[hi - 1], dirs[hi]
        w = (a - d0) / (d1 - d0)
        return (1.0 - w) * at(d0) + w * at(d1)


@dataclass
class Trial:
    campaign_seed: int
    index: int
    scenario: str
    friction: float
    payload_kg: float
    push_direction_deg: float
    push_impulse_ns: float
    push_duration_s: float
    push_time_s: float
    base_angle_noise: float
    velocity_noise: float
    joint_noise: float
    torque_noise: float
    latency_ticks: int
    mass_error: float
    mass_seed: int
    base_position_noise: float = 0.0  # (drawn last: the earlier draws of a (seed, i) are unchanged)
    imu_noise_scale: float = 1.0  # (drawn after it, for the same reason)
    imu_bias_scale: float = 1.0
    imu_seed: int = 0  # the IMU's and encoders' noise draws
    # (not drawn: facts of the scenario) the push's phase of the trot cycle (None: the scenario
    # does not trot from its start), and whether the state estimator is in the loop
    push_phase: float | None = None
    estimator_in_loop: bool = True

    @property
    def push_force_n(self) -> float:
        return self.push_impulse_ns / self.push_duration_s if self.push_duration_s > 0 else 0.0

    def nominal_push_limit_ns(self, env: Envelope) -> float:
        return env.nominal_push_fraction * env.push_margin_ns(
            self.push_direction_deg, self.push_phase
        )

    def nominal(self, env: Envelope) -> bool:
        """Inside the nominal envelope (the issue's item 3)."""
        return (
            self.friction >= env.nominal_friction_min
            and self.payload_kg <= env.nominal_payload_max_kg
            and self.push_impulse_ns <= self.nominal_push_limit_ns(env)
            and self.latency_ticks <= env.nominal_latency_max_ticks
            and abs(self.mass_error) <= env.nominal_mass_error_max
            and (self.estimator_in_loop or not env.nominal_estimator)
        )

    def to_dict(self) -> dict:
        return asdict(self)


def draw_trial(campaign_seed: int, index: int, scenarios: list[str], env: Envelope) -> Trial:
    """Trial `index` of the campaign `campaign_seed` (scenarios taken in turn)."""
    if not scenarios:
        raise ValueError("a campaign needs at least one scenario")
    rng = np.random.default_rng([campaign_seed, index])
    t = Trial(
        campaign_seed=campaign_seed,
        index=index,
        scenario=scenarios[index % len(scenarios)],
        friction=env.friction.draw(rng),
        payload_kg=env.payload_kg.draw(rng),
        push_direction_deg=float(rng.uniform(0.0, 360.0)),
        push_impulse_ns=env.push_impulse_ns.draw(rng),
        push_duration_s=env.push_duration_s.draw(rng),
        push_time_s=env.push_time_s.draw(rng),
        base_angle_noise=env.base_angle_noise.draw(rng),
        velocity_noise=env.velocity_noise.draw(rng),
        joint_noise=env.joint_noise.draw(rng),
        torque_noise=env.torque_noise.draw(rng),
        latency_ticks=int(rng.choice(env.latency_ticks)) if env.latency_ticks else 0,
        mass_error=float(env.mass_error),
        mass_seed=int(rng.integers(0, 2**31 - 1)),
        base_position_noise=env.base_position_noise.draw(rng),
        imu_noise_scale=env.imu_noise_scale.draw(rng),
        imu_bias_scale=env.imu_bias_scale.draw(rng),
        imu_seed=int(rng.integers(0, 2**31 - 1)),
    )
    lead_in, cycle, estimator = scenario_facts(t.scenario)
    if cycle is not None and t.push_time_s >= lead_in:
        t.push_phase = ((t.push_time_s - lead_in) / cycle) % 1.0
    t.estimator_in_loop = estimator
    return t


@lru_cache(maxsize=None)
def scenario_facts(name: str) -> tuple[float, float | None, bool]:
    """(trot lead-in s, trot cycle s or None when the scenario does not trot from its start,
    state estimator in the loop) of a shipped scenario."""
    s = load_scenario(name)
    loco, cycle, lead_in = s.locomotion, None, 0.0
    if loco is not None and loco.gait == "trot":
        params = resolve_gait_parameters(loco, "trot")
        cycle = float(params.cycle_time or DEFAULT_GAIT_PARAMETERS["trot"][0])
        lead_in = float(params.lead_in)
    return lead_in, cycle, isinstance(s.estimation, Filter)


def draw_trials(campaign_seed: int, n: int, scenarios: list[str], env: Envelope) -> list[Trial]:
    return [draw_trial(campaign_seed, i, scenarios, env) for i in range(n)]
