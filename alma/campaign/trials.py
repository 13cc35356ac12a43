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

import numpy as np


@dataclass
class Range:
    lo: float
    hi: float

    def draw(self, rng) -> float:
        return float(self.lo if self.hi <= self.lo else rng.uniform(self.lo, self.hi))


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
    # nominal: μ ≥ 0.6, payload ≤ 3.3 kg, push impulse below the locomotion margin
    nominal_friction_min: float = 0.6
    nominal_payload_max_kg: float = 3.3
    nominal_push_impulse_max_ns: float = (
        22.5  # 150 N × 0.15 s: survived from any side (push_recovery)
    )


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

    @property
    def push_force_n(self) -> float:
        return self.push_impulse_ns / self.push_duration_s if self.push_duration_s > 0 else 0.0

    def nominal(self, env: Envelope) -> bool:
        return (
            self.friction >= env.nominal_friction_min
            and self.payload_kg <= env.nominal_payload_max_kg
            and self.push_impulse_ns <= env.nominal_push_impulse_max_ns
        )

    def to_dict(self) -> dict:
        return asdict(self)


def draw_trial(campaign_seed: int, index: int, scenarios: list[str], env: Envelope) -> Trial:
    """Trial `index` of the campaign `campaign_seed` (scenarios taken in turn)."""
    if not scenarios:
        raise ValueError("a campaign needs at least one scenario")
    rng = np.random.default_rng([campaign_seed, index])
    return Trial(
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


def draw_trials(campaign_seed: int, n: int, scenarios: list[str], env: Envelope) -> list[Trial]:
    return [draw_trial(campaign_seed, i, scenarios, env) for i in range(n)]
