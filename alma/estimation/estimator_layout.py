"""Named layouts and the configuration of the state estimator (`state_estimator.py`).

The estimator's whole memory is one flat vector, so a LeafSystem keeps it as discrete state:

    memory = [ x (33) | P (27 × 27, row-major) | book-keeping (`BOOK`) ]

with x the nominal state and P the covariance of the error state δ (both `NOMINAL` / `ERROR`):

    x = [p_WS (3), v_WS (3), R_WS (9, row-major), c_1..c_4 (4 × 3), b_a (3), b_g (3)]
    δ = [δp (3), δv (3), δθ (3, world frame: R = Exp(δθ) R̂), δc_1..δc_4 (12), δb_a (3), δb_g (3)]

S is the IMU frame, c_i the world position of foot i's contact point (its foothold), b_a and b_g
the accelerometer and gyroscope biases (in S). `STATUS` is the named layout of the status
output, `COVARIANCE_DIAGONAL` the order of the covariance output (δ's order).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from alma.robot.sensor_models import EncoderSpec, ImuSpec

N_FEET = 4


class Layout:
    """Consecutive named blocks of a flat vector: `layout.slice(name)`, `layout.size`."""

    def __init__(self, blocks: list[tuple[str, int]]):
        self.names = tuple(name for name, _ in blocks)
        self._slices, start = {}, 0
        for name, size in blocks:
            self._slices[name] = slice(start, start + size)
            start += size
        self.size = start

    def slice(self, name: str) -> slice:
        return self._slices[name]

    def index(self, name: str) -> int:
        """The position of a one-entry block."""
        s = self._slices[name]
        assert s.stop - s.start == 1, name
        return s.start

    def __contains__(self, name: str) -> bool:
        return name in self._slices


NOMINAL = Layout([("p", 3), ("v", 3), ("R", 9), ("c", 3 * N_FEET), ("b_a", 3), ("b_g", 3)])
ERROR = Layout([("p", 3), ("v", 3), ("theta", 3), ("c", 3 * N_FEET), ("b_a", 3), ("b_g", 3)])
NX, NE = NOMINAL.size, ERROR.size  # 33, 27

BOOK = Layout(
    [
        ("stance_time", N_FEET),  # s since the foot's stance was confirmed (−1: not in stance)
        ("last_imu", 6),  # the last finite IMU sample (held over a rejected one)
        ("last_q_j", 18),
        ("last_qd_j", 18),  # the last finite encoder sample
        ("ticks", 1),
        ("imu_rejected", 1),
        ("encoder_rejected", 1),
        ("slips", 1),
        ("gate_streak", 1),
        ("diverged", 1),
        ("nis", 1),
        ("rows", 1),
        ("imu_rejected_now", 1),
        ("encoder_rejected_now", 1),
        ("slipped_now", N_FEET),
    ]
)

MEMORY = Layout([("x", NX), ("P", NE * NE), ("book", BOOK.size)])

# Divergence reasons (status `diverged`; latched once set).
DIVERGED_NONE, DIVERGED_COVARIANCE, DIVERGED_INNOVATION, DIVERGED_NON_FINITE = 0, 1, 2, 3
DIVERGED_REASONS = {
    DIVERGED_NONE: "none",
    DIVERGED_COVARIANCE: "covariance blow-up",
    DIVERGED_INNOVATION: "innovations beyond the chi-square gate",
    DIVERGED_NON_FINITE: "non-finite filter state",
}

STATUS = Layout(
    [
        ("ticks", 1),
        ("imu_rejected", 1),
        ("encoder_rejected", 1),
        ("imu_rejected_now", 1),
        ("encoder_rejected_now", 1),
        ("slips", 1),
        ("feet_in_stance", 1),
        ("gate_streak", 1),
        ("nis", 1),
        ("diverged", 1),
    ]
)
COVARIANCE_DIAGONAL = ERROR  # the covariance output is diag(P) in δ's order


def _deg(x: float) -> float:
    return math.radians(x)


@dataclass(frozen=True)
class EstimatorConfig:
    """Tuning of the filter. Noise figures are 1σ; densities per √Hz (continuous time)."""

    rate_hz: float = 400.0
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    imu: ImuSpec = field(default_factory=ImuSpec)  # the IMU's figures (turn-on biases for P0)
    encoders: EncoderSpec = field(default_factory=EncoderSpec)
    # process noise: the IMU's densities inflated for what the model leaves out (vibration,
    # impacts sampled at 400 Hz, the zero-order hold of ω over a tick)
    accel_noise_density: float = 0.02  # m/s²/√Hz
    gyro_noise_density: float = 1e-3  # rad/s/√Hz
    accel_bias_walk: float = 1e-4  # m/s³/√Hz
    gyro_bias_walk: float = 1e-5  # rad/s²/√Hz
    foothold_walk: float = 0.02  # m/√s, a stance foot's contact point (creep of the feet in turns)
    # leg kinematics
    kinematic_position_sigma: float = 0.005  # m, foot position model error
    kinematic_velocity_sigma: tuple[float, float, float] = (
        0.05,
        0.05,
        0.15,
    )  # m/s, world (Pronto's ANYmal B)
    # the foot's compliance: the contact point sinks by f_z / k under load (a rubber foot; in the
    # sim the point contact's penetration, 9.3e4 N/m fitted on a trot recording); 0: rigid
    foot_stiffness: float = 9.3e4  # N/m
    # a stance foot's contact point sinks at (ground_sink_rate + ground_compliance · f_z) ·
    # exp(−τ/ground_settling_time), τ its time in stance (soft ground that settles; the sim's SAP
    # point contact creeps down under load, ~2 mm per trot stance, and pops back at lift-off);
    # 0, 0: firm ground; ground_settling_time 0: no settling (a constant rate)
    ground_sink_rate: float = 0.0  # m/s
    ground_compliance: float = 0.0  # m/s per N of normal force
    ground_settling_time: float = 0.0  # s
    # stance: schedule AND force; one of the two alone = an uncertain foot (velocity only, 1/trust noise)
    stance_force_threshold: float = 82.0  # N, normal force (Pronto's ANYmal B `stance_threshold`)
    # ... or this fraction of the foot's share of the weight, when lower (four feet down carry
    # ~87 N each: 82 N would call half of them uncertain); robot_weight 0: the threshold alone
    stance_force_fraction: float = 0.5
    robot_weight: float = 0.0  # N (the caller's RobotModel.total_mass × g)
    uncertain_trust: float = 0.01  # noise × 100
    trust_ramp_s: float = 0.02  # trust ramps from `uncertain_trust` to 1 over this after touchdown
    slip_gate: float = 16.27  # χ²(3) at 0.999: a foot's innovation beyond it is a slip
    # divergence: innovations beyond χ²(m) at this probability for `divergence_ticks` in a row,
    # or σ of v or of roll/pitch beyond these
    divergence_probability: float = 0.99999
    divergence_ticks: int = 40
    divergence_velocity_sigma: float = 1.0  # m/s
    divergence_attitude_sigma: float = _deg(10.0)  # rad
    # unobservable directions (absolute x, y, yaw): covariance capped at these σ
    max_xy_sigma: float = 1.0  # m
    max_yaw_sigma: float = _deg(30.0)  # rad
    # initial uncertainty
    initial_position_sigma: float = 0.001  # m
    initial_velocity_sigma: float = 0.05  # m/s
    initial_roll_pitch_sigma: float = _deg(1.0)  # rad
    initial_yaw_sigma: float = _deg(0.1)  # rad
    initial_bias_scale: float = 1.5  # P0 of the biases: this × the IMU's turn-on σ

    def check(self) -> None:
        for name in (
            "rate_hz",
            "accel_noise_density",
            "gyro_noise_density",
            "kinematic_position_sigma",
            "stance_force_threshold",
            "slip_gate",
            "max_xy_sigma",
            "max_yaw_sigma",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"estimation.{name} must be finite and > 0, got {v!r}")
        if not 0 < self.uncertain_trust <= 1:
            raise ValueError(
                f"estimation.uncertain_trust must be in (0, 1], got {self.uncertain_trust!r}"
            )
        if not 0 < self.divergence_probability < 1:
            raise ValueError("estimation.divergence_probability must be in (0, 1)")
        if self.divergence_ticks < 1:
            raise ValueError("estimation.divergence_ticks must be >= 1")


@dataclass
class EstimatorInputs:
    """One tick's measurements, as the caller gives them.

    imu: [f_S (3), ω_S (3)] in the IMU frame. joint_positions, joint_velocities: the encoders
    (18, RobotModel.joint_names order). foot_positions: (4, 3) foot sphere centres in the base
    frame B; foot_jacobians: (4, 3, 3) their derivatives w.r.t. the leg's three joints (B);
    foot_rotational_jacobians: (4, 3, 3) the foot link's angular velocity in B per leg joint
    rate (for rolling); each foot's joints are the estimator's `leg_joints` (indices into the
    joint vectors). contact_schedule: (4) the planner's flags; foot_force_z: (4) normal force on
    each foot (N), e.g. the momentum observer's.
    """

    imu: np.ndarray
    joint_positions: np.ndarray
    joint_velocities: np.ndarray
    foot_positions: np.ndarray
    foot_jacobians: np.ndarray
    foot_rotational_jacobians: np.ndarray
    contact_schedule: np.ndarray
    foot_force_z: np.ndarray


@dataclass
class EstimatorOutput:
    """q (25), v (24) in Drake's floating-base layout, diag(P) (27, δ's order), status (`STATUS`)."""

    q: np.ndarray
    v: np.ndarray
    covariance_diagonal: np.ndarray
    status: np.ndarray

    @property
    def state(self) -> np.ndarray:
        return np.concatenate([self.q, self.v])

    def status_value(self, name: str) -> float:
        return float(self.status[STATUS.index(name)])
