"""The scenario's `estimation:` (a tagged union): what the controllers read as the robot's state.

    estimation: !TrueState {}       # the station's `estimated_state`: the plant's state (plus
                                    # `sensing` noise); for debugging and A/B comparisons
    estimation: !Filter {...}       # the state estimator in the loop (issue 15): the sim station
                                    # gets the raw sensors (IMU, encoders), the controllers read
                                    # `alma.estimation.estimator_system.StateEstimator`'s estimate

The IMU's error model is `alma.robot.sensor_models.ImuSpec` (Xsens MTi-100), its noise and
biases scaled by `imu_noise_scale` / `imu_bias_scale`; the filter's own tuning is
`EstimatorConfig`'s, with the fields below overriding it.
"""

import math
import typing
from dataclasses import dataclass, field, replace

from alma.estimation.estimator_layout import EstimatorConfig
from alma.robot.sensor_models import ImuSpec


@dataclass
class TrueState:
    """The controllers read the station's `estimated_state` (no estimator in the loop)."""


@dataclass
class Filter:
    """The state estimator in the loop."""

    backend: str = "native"  # the compiled core, or "python" (the numpy reference)
    seed: int = 0  # the sensors' noise draws (IMU stream 0, encoders stream 1)
    imu_noise_scale: float = 1.0  # × the MTi-100's noise densities
    imu_bias_scale: float = 1.0  # × its turn-on biases and bias instabilities
    # A stance contact point's sink (EstimatorConfig): (ground_sink_rate + ground_compliance·f_z)
    # · exp(−τ/ground_settling_time), τ its time in stance. The sim's SAP point contact lets a
    # loaded foot settle into the ground: ∝ load, fast at touchdown, then slower (measured on the
    # true state: 2.3 mm in a 0.4 s trot stance, 1.3 mm after 0.4 s and 1–2 mm in all of a 1.6 s
    # static-walk stance). Fitted on replayed recordings (`experiments/estimator_replay`): height
    # RMS 1.9 mm on the 20 s trot and 1.5 mm on the 12 s static walk, against 1.3 and 14 mm at a
    # constant 4 mm/s. A robot on firm ground: 0, 0.
    ground_sink_rate: float = 0.0  # m/s
    ground_compliance: float = 6.2e-5  # m/s per N of normal force
    ground_settling_time: float = 0.25  # s
    foothold_walk: float = 0.02  # m/√s, a stance contact point's random walk
    kinematic_velocity_sigma: list[float] = field(default_factory=lambda: [0.05, 0.05, 0.15])  # m/s
    stance_force_threshold: float = 82.0  # N

    def problems(self) -> list[tuple[str, str]]:
        out = []
        if self.backend not in ("native", "python"):
            out.append(("estimation.backend", f"must be native or python, got {self.backend!r}"))
        for name in (
            "imu_noise_scale",
            "imu_bias_scale",
            "foothold_walk",
            "stance_force_threshold",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                out.append((f"estimation.{name}", f"must be > 0, got {v}"))
        for name in ("ground_sink_rate", "ground_compliance", "ground_settling_time"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                out.append((f"estimation.{name}", f"must be >= 0, got {v}"))
        s = self.kinematic_velocity_sigma
        if len(s) != 3 or not all(math.isfinite(x) and x > 0 for x in s):
            out.append(("estimation.kinematic_velocity_sigma", f"needs 3 values > 0, got {s}"))
        if not 0 <= self.seed < 2**31:
            out.append(("estimation.seed", f"must be in [0, 2^31), got {self.seed}"))
        return out

    def imu_spec(self):

        base, n, b = ImuSpec(), self.imu_noise_scale, self.imu_bias_scale
        return replace(
            base,
            accel_noise_density=n * base.accel_noise_density,
            gyro_noise_density=n * base.gyro_noise_density,
            accel_bias_instability=b * base.accel_bias_instability,
            gyro_bias_instability=b * base.gyro_bias_instability,
            accel_turn_on_bias=b * base.accel_turn_on_bias,
            gyro_turn_on_bias=b * base.gyro_turn_on_bias,
        )

    def estimator_config(self, rate_hz: float = 400.0):

        return EstimatorConfig(
            rate_hz=rate_hz,
            imu=self.imu_spec(),
            ground_sink_rate=self.ground_sink_rate,
            ground_compliance=self.ground_compliance,
            ground_settling_time=self.ground_settling_time,
            foothold_walk=self.foothold_walk,
            kinematic_velocity_sigma=tuple(float(x) for x in self.kinematic_velocity_sigma),
            stance_force_threshold=self.stance_force_threshold,
        )


Estimation = typing.Union[TrueState, Filter]
ESTIMATOR_CONTACT = (
    "estimator_contact_state"  # the station-with-estimator's input: the planner's contact_state
)


def uses_filter(scenario) -> bool:
    return isinstance(getattr(scenario, "estimation", None), Filter)
