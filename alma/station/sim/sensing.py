"""Imperfect sensing and actuation of the simulated robot: measurement noise and latency.

These belong to the (simulated) hardware, so they live inside the sim station: its
`estimated_state` and `measured_joint_torques` outputs carry the noise, and its `actuation`
input reaches the plant `latency_ticks` controller periods late. The controller diagram does
not change (on the real robot the noise is real). With the defaults nothing is added.

Noise is white, Gaussian, resampled every `1/rate_hz` and drawn from
`default_rng([seed, k])` at sample k, so a run is reproducible whatever else happens in the
process. The base orientation is perturbed by a random rotation Exp(δθ) (Drake's
`AngleAxis`), so the quaternion stays a unit quaternion.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.primitives import DiscreteTimeDelay

from alma.common.so3 import unit_quaternion
from alma.station.sim.drives import add_drive_limits


@dataclass
class Sensing:
    """Standard deviations of the measurement noise and the actuation latency."""

    base_angle_noise: float = 0.0  # rad, base orientation
    base_position_noise: float = 0.0  # m
    joint_position_noise: float = 0.0  # rad
    velocity_noise: float = 0.0  # rad/s and m/s, every generalized velocity
    torque_noise: float = 0.0  # N·m, measured joint torques
    latency_ticks: int = 0  # actuation delay, in controller periods
    rate_hz: float = 1000.0  # noise sample rate
    seed: int = 0

    @property
    def noisy(self) -> bool:
        return any(
            v > 0
            for v in (
                self.base_angle_noise,
                self.base_position_noise,
                self.joint_position_noise,
                self.velocity_noise,
                self.torque_noise,
            )
        )

    def check(self) -> None:
        for name in (
            "base_angle_noise",
            "base_position_noise",
            "joint_position_noise",
            "velocity_noise",
            "torque_noise",
        ):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"sensing.{name} must be finite and >= 0, got {v!r}")
        if self.latency_ticks < 0:
            raise ValueError(f"sensing.latency_ticks must be >= 0, got {self.latency_ticks!r}")
        if not (np.isfinite(self.rate_hz) and 0 < self.rate_hz <= 100_000):
            raise ValueError(f"sensing.rate_hz must be in (0, 100000] Hz, got {self.rate_hz!r}")


def state_noise_sample(rng, nq: int, nv: int, s: Sensing) -> np.ndarray:
    """One sample [δθ (3), δp (3), δq_j (nq − 7), δv (nv)] of the state noise."""
    out = np.empty(6 + (nq - 7) + nv)
    out[0:3] = rng.normal(0.0, s.base_angle_noise, 3) if s.base_angle_noise else 0.0
    out[3:6] = rng.normal(0.0, s.base_position_noise, 3) if s.base_position_noise else 0.0
    out[6 : nq - 1] = (
        rng.normal(0.0, s.joint_position_noise, nq - 7) if s.joint_position_noise else 0.0
    )
    out[nq - 1 :] = rng.normal(0.0, s.velocity_noise, nv) if s.velocity_noise else 0.0
    return out


def apply_state_noise(x: np.ndarray, noise: np.ndarray, nq: int) -> np.ndarray:
    """x = [q (quat wxyz, xyz, joints); v] with the sample of `state_noise_sample` applied."""
    y = x.copy()
    dtheta = noise[0:3]
    angle = float(np.linalg.norm(dtheta))  # (scaled: dθ·dθ underflows for tiny samples)
    if angle > 1e-12:  # below that the rotation is nothing, and its axis is not well defined
        quat = unit_quaternion(x[0:4])
        dq = AngleAxis(angle, dtheta / angle).quaternion()
        y[0:4] = dq.multiply(quat).wxyz()
    y[4:7] += noise[3:6]
    y[7:nq] += noise[6 : nq - 1]
    y[nq:] += noise[nq - 1 :]
    return y


class StateNoise(LeafSystem):
    """`state_in` (nq + nv) → `state_out`: the state with a sample of measurement noise."""

    def __init__(self, nq: int, nv: int, sensing: Sensing, stream: int = 0):
        super().__init__()
        self.set_name("state_noise")
        self._nq, self._nv, self._s, self._stream = nq, nv, sensing, stream
        self._in = self.DeclareVectorInputPort("state_in", nq + nv)
        self._noise = self.DeclareDiscreteState(6 + (nq - 7) + nv)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / sensing.rate_hz, 0.0, self._sample)
        self.DeclareVectorOutputPort(
            "state_out",
            nq + nv,
            self._output,
            prerequisites_of_calc={self.xd_ticket(), self._in.ticket()},
        )

    def _sample(self, context, state):
        k = int(round(context.get_time() * self._s.rate_hz))
        rng = np.random.default_rng([self._s.seed, self._stream, k])
        state.get_mutable_vector(self._noise).SetFromVector(
            state_noise_sample(rng, self._nq, self._nv, self._s)
        )

    def _output(self, context, output: BasicVector):
        x = self._in.Eval(context)
        output.SetFromVector(
            apply_state_noise(x, context.get_discrete_state(self._noise).value(), self._nq)
        )


class VectorNoise(LeafSystem):
    """`in` → `out` = in + N(0, σ²) per entry, resampled at `rate_hz`."""

    def __init__(self, size: int, sigma: float, rate_hz: float, seed: int, stream: int = 1):
        super().__init__()
        self.set_name("torque_noise")
        self._sigma, self._rate, self._seed, self._stream = sigma, rate_hz, seed, stream
        self._in = self.DeclareVectorInputPort("in", size)
        self._noise = self.DeclareDiscreteState(size)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / rate_hz, 0.0, self._sample)
        self.DeclareVectorOutputPort(
            "out", size, self._output, prerequisites_of_calc={self.xd_ticket(), self._in.ticket()}
        )

    def _sample(self, context, state):
        k = int(round(context.get_time() * self._rate))
        rng = np.random.default_rng([self._seed, self._stream, k])
        state.get_mutable_vector(self._noise).SetFromVector(
            rng.normal(0.0, self._sigma, self._in.size())
        )

    def _output(self, context, output: BasicVector):
        output.SetFromVector(
            self._in.Eval(context) + context.get_discrete_state(self._noise).value()
        )


def add_sensing(
    builder, plant, robot, sensing: Sensing, controller_rate_hz: float, model=None, carried=()
):
    """The ports the station exports for actuation, state and measured torques, through the
    noise and delay systems that `sensing` asks for (the plant's own ports when none), and the
    drives' speed limit (`drives.DriveLimits`) in front of the plant when `model` is given."""
    sensing.check()
    actuation = plant.get_actuation_input_port(robot)
    if model is not None:
        actuation = add_drive_limits(builder, plant, robot, model, actuation, carried)
    state = plant.get_state_output_port(robot)
    torques = plant.get_net_actuation_output_port(robot)
    if sensing.latency_ticks:
        # The delay samples its input at the controller's ticks, when the controller's output
        # still holds the previous tick's command (discrete updates at one instant see the state
        # before it): the sampling is itself one tick, the buffer holds the others. The command
        # of tick k then reaches the plant at tick k + latency_ticks (tests/station/test_sensing.py).
        delay = builder.AddNamedSystem(
            "actuation_latency",
            DiscreteTimeDelay(
                1.0 / controller_rate_hz, int(sensing.latency_ticks) - 1, actuation.size()
            ),
        )
        builder.Connect(delay.get_output_port(), actuation)
        actuation = delay.get_input_port()
    if (
        sensing.base_angle_noise
        or sensing.base_position_noise
        or sensing.joint_position_noise
        or sensing.velocity_noise
    ):
        noise = builder.AddSystem(
            StateNoise(plant.num_positions(robot), plant.num_velocities(robot), sensing)
        )
        builder.Connect(state, noise.get_input_port())
        state = noise.get_output_port()
    if sensing.torque_noise:
        noise = builder.AddSystem(
            VectorNoise(torques.size(), sensing.torque_noise, sensing.rate_hz, sensing.seed)
        )
        builder.Connect(torques, noise.get_input_port())
        torques = noise.get_output_port()
    return actuation, state, torques
