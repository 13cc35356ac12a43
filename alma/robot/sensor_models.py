"""The robot's proprioceptive sensors and their error models: the base IMU and the joint encoders.

Pure numpy, no Drake systems: the sim station's samplers (`alma/station/imu_sensors.py`) call
these steps, and the state estimator takes its noise figures from the same specs.

**Which IMU.** ANYmal B carries an Xsens MTi-100 (Pronto's ANYmal B configuration,
ori-drs/pronto `examples/anymal_b/pronto_anymal_b/config/state_estimator.yaml`: "Xsens MTi 100",
sampled at 400 Hz, `timestep_dt: 0.0025`), mounted upside down on the base as `imu_link` of the
upstream description (joint `imu_joint`: xyz 0.038 0.06245 0.1837, rpy 0 π 0). Its figures are the
Xsens (Movella) 100-series IMU's, from the MTi-300 datasheet (Movella, May 2023; the MTi-100,
-200 and -300 share the 100-series inertial sensors):

    gyroscope      noise density 0.01 °/s/√Hz    in-run bias stability 10 °/h   range 450 °/s
    accelerometer  noise density 60 µg/√Hz       in-run bias stability 15 µg    range 20 g

and the turn-on gyroscope bias repeatability of ±0.5 °/s over a year that Xsens gives for the 10-
and 100-series (Xsens knowledge base, "Bias repeatability of gyroscopes"; taken as 3σ). The
datasheet gives no turn-on figure for the accelerometer. We take σ = 0.01 m/s² (≈ 1 mg): a
horizontal accelerometer bias b tilts the apparent gravity by b/g, and this σ keeps that tilt
(0.06° at 1σ, 0.2° at 3.5σ) inside the 0.2° static roll/pitch accuracy that Xsens specifies for
the 100-series VRU/AHRS, which this effect bounds.

**IMU error model** (per axis, sample k at rate r = 1/Δt, measurement in the IMU frame S):

    ỹ_k = sat(y_k + b_k + σ_w n_k),        σ_w = N · √r            (N the noise density)
    b_{k+1} = b_k + σ_b n'_k,              σ_b = K · √Δt           (bias random walk)
    b_0 ~ N(0, σ_0²)                                               (turn-on bias)

with y = [f_S; ω_S] the ideal specific force and angular rate, n, n' standard normal. The
datasheet gives the bias instability B (the flat floor of the Allan deviation), not a rate random
walk K. We model the in-run drift as a random walk whose Allan deviation K √(τ/3) reaches B at
τ_c = 1000 s, so K = B √(3/τ_c). sat clips to the full range.

The ideal sample y is the strapdown-integrated one of the MTi's Δv/Δθ output over the sample
interval [t_{k−1}, t_k] (`imu_ideal_from_motion`): ω̄ = Log(R_{k−1}ᵀR_k)/Δt and
f̄ = R_{k−1}ᵀ((v_k − v_{k−1})/Δt − g), with R, v the sensor frame's attitude and velocity.

Every draw comes from `numpy.random.default_rng([seed, stream, k + 1])` (k = −1 for the turn-on
bias). A sample depends only on (seed, stream, k) and the bias state, so the bias (6 numbers)
lives in a Drake Context as discrete state and each step is pure: (b_k, y_k, k) → (ỹ_k, b_{k+1}).

**Encoder model** (joint position q, rate q̇, per joint): q̃ = Δ·round((q + σ_q n)/Δ) with
Δ = 2π/2^bits, and q̇ = q̇ + σ_q̇ n. The default is a 17-bit absolute encoder on the joint output
(Δ = 48 µrad), a common class for series-elastic joint modules; we found no published figure for
ANYdrive's own encoder. The rate noise σ_q̇ = 0.01 rad/s stands for a rate derived from the
motor-side encoder through the gear.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from pydrake.math import RotationMatrix

STANDARD_GRAVITY = 9.80665  # m/s² (g0, for figures given in g)
IMU_SIZE = 6  # [specific force (3), angular rate (3)]
BIAS_SIZE = 6  # [accelerometer bias (3), gyroscope bias (3)]


@dataclass(frozen=True)
class ImuSpec:
    """Error figures of a MEMS IMU (defaults: Xsens MTi-100 — see the module docstring)."""

    name: str = "Xsens MTi-100"
    rate_hz: float = 400.0
    accel_noise_density: float = 60e-6 * STANDARD_GRAVITY  # m/s²/√Hz
    gyro_noise_density: float = math.radians(0.01)  # rad/s/√Hz
    accel_bias_instability: float = 15e-6 * STANDARD_GRAVITY  # m/s²
    gyro_bias_instability: float = math.radians(10.0) / 3600.0  # rad/s
    bias_time_s: float = 1000.0  # τ_c where the bias random walk reaches the bias instability
    accel_turn_on_bias: float = 0.01  # σ_0, m/s²
    gyro_turn_on_bias: float = math.radians(0.5) / 3.0  # σ_0, rad/s (±0.5 °/s as 3σ)
    accel_range: float = 20.0 * STANDARD_GRAVITY  # m/s²
    gyro_range: float = math.radians(450.0)  # rad/s

    @property
    def accel_bias_walk_density(self) -> float:
        """K_a = B_a √(3/τ_c), m/s³/√Hz."""
        return self.accel_bias_instability * math.sqrt(3.0 / self.bias_time_s)

    @property
    def gyro_bias_walk_density(self) -> float:
        """K_g = B_g √(3/τ_c), rad/s²/√Hz."""
        return self.gyro_bias_instability * math.sqrt(3.0 / self.bias_time_s)

    @property
    def white_sigma(self) -> np.ndarray:
        """σ_w per axis of one sample, [accel (3), gyro (3)]."""
        r = math.sqrt(self.rate_hz)
        return np.repeat([self.accel_noise_density * r, self.gyro_noise_density * r], 3)

    @property
    def walk_sigma(self) -> np.ndarray:
        """σ_b per axis of one sample's bias step, [accel (3), gyro (3)]."""
        s = math.sqrt(1.0 / self.rate_hz)
        return np.repeat([self.accel_bias_walk_density * s, self.gyro_bias_walk_density * s], 3)

    @property
    def turn_on_sigma(self) -> np.ndarray:
        return np.repeat([self.accel_turn_on_bias, self.gyro_turn_on_bias], 3)

    @property
    def full_range(self) -> np.ndarray:
        return np.repeat([self.accel_range, self.gyro_range], 3)

    def scaled(self, noise: float = 1.0, bias: float = 1.0) -> ImuSpec:
        """The same IMU with its white noise × `noise` and its biases (turn-on and walk) × `bias`
        (a campaign's draws, or an ideal IMU with both 0)."""
        return replace(
            self,
            accel_noise_density=self.accel_noise_density * noise,
            gyro_noise_density=self.gyro_noise_density * noise,
            accel_bias_instability=self.accel_bias_instability * bias,
            gyro_bias_instability=self.gyro_bias_instability * bias,
            accel_turn_on_bias=self.accel_turn_on_bias * bias,
            gyro_turn_on_bias=self.gyro_turn_on_bias * bias,
        )

    def check(self) -> None:
        for name in ("rate_hz", "bias_time_s", "accel_range", "gyro_range"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"imu.{name} must be finite and > 0, got {v!r}")
        for name in (
            "accel_noise_density",
            "gyro_noise_density",
            "accel_bias_instability",
            "gyro_bias_instability",
            "accel_turn_on_bias",
            "gyro_turn_on_bias",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"imu.{name} must be finite and >= 0, got {v!r}")


def _rng(seed: int, stream: int, k: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), int(stream), int(k) + 1])


def imu_turn_on_bias(spec: ImuSpec, seed: int, stream: int = 0) -> np.ndarray:
    """b_0 = [b_a (3), b_g (3)] ~ N(0, σ_0²), drawn from (seed, stream) alone."""
    return _rng(seed, stream, -1).standard_normal(BIAS_SIZE) * spec.turn_on_sigma


def imu_step(
    spec: ImuSpec, bias: np.ndarray, k: int, ideal: np.ndarray, seed: int, stream: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Sample k: (ỹ_k = sat(y_k + b_k + σ_w n_k), b_{k+1}); `ideal` = y_k = [f_S; ω_S]."""
    n = _rng(seed, stream, k).standard_normal(2 * IMU_SIZE)
    limit = spec.full_range
    measured = np.clip(
        np.asarray(ideal, float) + bias + spec.white_sigma * n[:IMU_SIZE], -limit, limit
    )
    return measured, np.asarray(bias, float) + spec.walk_sigma * n[IMU_SIZE:]


def imu_ideal_from_motion(
    R0: np.ndarray, R1: np.ndarray, v0: np.ndarray, v1: np.ndarray, dt: float, g_W: np.ndarray
) -> np.ndarray:
    """The strapdown-integrated ideal sample over [t0, t1] (an MTi's Δv/Δθ outputs over Δt):
    ω̄ = Log(R0ᵀR1)/Δt and f̄ = R0ᵀ((v1 − v0)/Δt − g), R, v the sensor frame's attitude and
    velocity in W. A filter propagating R1 = R0 Exp(ω̄Δt), v1 = v0 + (R0 f̄ + g)Δt is then exact."""
    aa = RotationMatrix(R0.T @ R1).ToAngleAxis()
    w = aa.axis() * aa.angle() / dt
    f = R0.T @ ((np.asarray(v1) - np.asarray(v0)) / dt - np.asarray(g_W))
    return np.concatenate([f, w])


@dataclass(frozen=True)
class EncoderSpec:
    """Joint encoders (defaults: 17-bit absolute, see the module docstring)."""

    bits: int = 17
    position_noise: float = 0.0  # σ_q, rad (before quantisation)
    velocity_noise: float = 0.01  # σ_q̇, rad/s
    rate_hz: float = 400.0

    @property
    def resolution(self) -> float:
        """Δ = 2π / 2^bits (0 bits: no quantisation)."""
        return 2.0 * math.pi / 2**self.bits if self.bits > 0 else 0.0

    def check(self) -> None:
        if not (0 <= self.bits <= 32):
            raise ValueError(f"encoder.bits must be in [0, 32], got {self.bits!r}")
        for name in ("position_noise", "velocity_noise"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"encoder.{name} must be finite and >= 0, got {v!r}")
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"encoder.rate_hz must be finite and > 0, got {self.rate_hz!r}")


def encoder_step(
    spec: EncoderSpec, q: np.ndarray, qd: np.ndarray, k: int, seed: int, stream: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Sample k of the joint encoders: (q̃, q̇̃) from the true joint positions and rates."""
    q, qd = np.asarray(q, float), np.asarray(qd, float)
    n = _rng(seed, stream, k).standard_normal(2 * q.size)
    q_meas = q + spec.position_noise * n[: q.size]
    if spec.resolution > 0.0:
        q_meas = spec.resolution * np.round(q_meas / spec.resolution)
    return q_meas, qd + spec.velocity_noise * n[q.size :]
