"""The simulated robot's proprioceptive sensors: the base IMU and the joint encoders (sim side).

**Ideal IMU.** Drake's `Accelerometer(body, X_BS, g_W)` and `Gyroscope(body, X_BS)` (ideal: no
noise, no bias; pydrake has no `AddToDiagram` for them) are wired by hand to the plant's
`body_poses`, `body_spatial_velocities` and `body_spatial_accelerations` outputs. They give, in
the sensor frame S, the instantaneous

    f_S = R_WSᵀ (a_WS − g_W)        (specific force: at rest +g up, in free fall 0)
    ω_S = R_WSᵀ ω_WB                (angular rate of the body)

The sensor frame is ANYmal B's `imu_link` (welded to `base` at xyz 0.038 0.06245 0.1837,
rpy 0 π 0: mounted upside down), so at rest the IMU reads f_S = [0, 0, −9.81] (its z axis points
down) where a sensor frame aligned with the world reads [0, 0, 9.81].

**Sampling.** `ImuSampler` outputs `measured_imu` = [f̄_S (3); ω̄_S (3)] at `spec.rate_hz`
(≥ 400 Hz) with the error model of `alma.robot.sensor_models` (white noise, bias random walk,
turn-on bias, saturation). By default (`integrated=True`) the ideal sample is the
strapdown-integrated one over the sample interval, as the MTi's Δv/Δθ outputs are: from the
sensor frame's pose and velocity at the interval's ends (`imu_ideal_from_motion`), which follow
from the floating base's state (the IMU is welded to the base; the plant's state port, not its
sampled body-velocity port, which lags a step). Sampling the
instantaneous accelerometer instead (`integrated=False`) sees one 1 ms plant step in 2.5: on
the trot it aliases the contact impulses into 2–6 cm/s of velocity error per second of
integration. The sample of interval (t_{k−1}, t_k] is computed in the output from the plant's
state at t_k and the state the sampler kept at t_{k−1} (bias, R, v: its discrete state,
updated at each t_k, at offset 0 like every 400 Hz reader), so a discrete reader at t_k sees it
without delay, and integrating the samples reproduces the velocity that reader sees (the first
interval after initialization may span one plant step more); after that update the output holds
the sample until the next interval is longer than half a period. The plant's state
changes on its own grid (1 ms): a 2.5 ms interval spans two or three plant steps, so consecutive
samples alternate around the interval mean (in free fall f̄ reads ±0.2 g); normalised by the
nominal interval, the Δv a filter integrates is exactly the plant's, and the alternation
cancels over 5 ms.

`EncoderSampler` has no state: `measured_joint_positions` and `measured_joint_velocities`
(RobotModel.joint_names order) are the plant's current joint state with the encoder model's
draws of the last sample index k = ⌊t·rate⌋. Every draw depends only on (seed, stream, k): runs
are reproducible and two Contexts share nothing.

`add_imu_sensors(builder, plant, instance, model, ...)` adds all of it next to a finalized plant
and returns the output ports by name. This module imports nothing of planning or manipulation
(it will live in `station/sim/`).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.sensors import Accelerometer, Gyroscope

from alma.robot.sensor_models import (
    BIAS_SIZE,
    IMU_SIZE,
    EncoderSpec,
    ImuSpec,
    encoder_step,
    imu_ideal_from_motion,
    imu_step,
    imu_turn_on_bias,
)

IMU_FRAME = "imu_link"
MEASURED_IMU = "measured_imu"  # [f_S (3) m/s²; ω_S (3) rad/s], IMU frame
MEASURED_JOINT_POSITIONS = "measured_joint_positions"  # (18) rad
MEASURED_JOINT_VELOCITIES = "measured_joint_velocities"  # (18) rad/s
SENSOR_PORTS = (MEASURED_IMU, MEASURED_JOINT_POSITIONS, MEASURED_JOINT_VELOCITIES)

# ImuSampler's discrete state
_BIAS = slice(0, BIAS_SIZE)  # b_k of the interval being sampled
_V0 = slice(6, 9)  # v_WS at the last sample time
_R0 = slice(9, 18)  # R_WS there (row-major)
_T0 = 18  # the last sample time
_HELD = slice(19, 25)  # the last sample
_N_STATE = 25


def imu_mount(plant, instance) -> tuple[object, RigidTransform]:
    """(body B the IMU is fixed on, X_BS) of the `imu_link` frame in the robot description."""
    frame = plant.GetFrameByName(IMU_FRAME, instance)
    return frame.body(), frame.GetFixedPoseInBodyFrame()


def base_to_imu(plant, instance, base_body: str) -> RigidTransform:
    """X_BS: the IMU frame in the base body's frame (what the estimator needs)."""
    body, X_BodyS = imu_mount(plant, instance)
    base = plant.GetBodyByName(base_body, instance)
    if body.index() == base.index():
        return X_BodyS
    ctx = plant.CreateDefaultContext()
    return plant.CalcRelativeTransform(ctx, base.body_frame(), body.body_frame()) @ X_BodyS


class ImuSampler(LeafSystem):
    """`state` (the robot's [q; v]), `specific_force`, `angular_rate` (the ideal Drake sensors')
    → `measured_imu` (6), sampled with errors (module docstring). X_BS: the IMU on the base."""

    def __init__(
        self,
        spec: ImuSpec,
        X_BS: RigidTransform,
        g_W,
        nq: int,
        nv: int,
        seed: int = 0,
        stream: int = 0,
        integrated: bool = True,
    ):
        super().__init__()
        spec.check()
        self.set_name("imu_sampler")
        self._spec, self._seed, self._stream, self._integrated = (
            spec,
            int(seed),
            int(stream),
            integrated,
        )
        self._dt = 1.0 / spec.rate_hz
        self._R_BS, self._p_BS = X_BS.rotation().matrix(), X_BS.translation()
        self._g, self._nq = np.asarray(g_W, float), nq
        self._state = self.DeclareVectorInputPort("state", nq + nv)
        self._f = self.DeclareVectorInputPort("specific_force", 3)
        self._w = self.DeclareVectorInputPort("angular_rate", 3)
        self._x = self.DeclareDiscreteState(_N_STATE)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        # offset 0, as every 400 Hz reader's (ZOHs, controllers): the same event times exactly, so
        # a reader at t_k and this sampler see the plant's state at t_k alike
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._sample)
        self.DeclareVectorOutputPort(
            MEASURED_IMU, IMU_SIZE, self._output, prerequisites_of_calc={self.all_sources_ticket()}
        )

    def _motion(self, context) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(R_WS, v_WS, ω_W) of the sensor frame now, from the floating base's state."""
        x = self._state.Eval(context)
        q, v = x[: self._nq], x[self._nq :]
        R_WB = RotationMatrix(Quaternion(q[0:4] / np.linalg.norm(q[0:4]))).matrix()
        w_W = v[0:3]
        return R_WB @ self._R_BS, v[3:6] + np.cross(w_W, R_WB @ self._p_BS), w_W

    def _ideal(self, context, x) -> np.ndarray:
        if not self._integrated:
            return np.concatenate([self._f.Eval(context), self._w.Eval(context)])
        R1, v1, _ = self._motion(context)
        return imu_ideal_from_motion(x[_R0].reshape(3, 3), R1, x[_V0], v1, self._dt, self._g)

    def _k(self, x) -> int:
        return int(round(x[_T0] * self._spec.rate_hz)) + 1  # the interval ending at t_k

    def _initialize(self, context, state):
        R, v, w_W = self._motion(context)
        ideal = (
            np.concatenate([R.T @ (-self._g), R.T @ w_W])
            if self._integrated
            else np.concatenate([self._f.Eval(context), self._w.Eval(context)])
        )
        held, bias = imu_step(
            self._spec,
            imu_turn_on_bias(self._spec, self._seed, self._stream),
            0,
            ideal,
            self._seed,
            self._stream,
        )
        x = np.zeros(_N_STATE)
        x[_BIAS], x[_V0], x[_R0], x[_T0], x[_HELD] = bias, v, R.ravel(), context.get_time(), held
        state.get_mutable_vector(self._x).SetFromVector(x)

    def _sample(self, context, state):
        x = context.get_discrete_state(self._x).value().copy()
        if context.get_time() - x[_T0] < 0.5 * self._dt:  # at t_0, right after the initialization
            return
        measured, bias = imu_step(
            self._spec, x[_BIAS], self._k(x), self._ideal(context, x), self._seed, self._stream
        )
        R, v, _ = self._motion(context)
        x[_BIAS], x[_V0], x[_R0], x[_T0], x[_HELD] = (
            bias,
            v,
            R.ravel(),
            context.get_time(),
            measured,
        )
        state.get_mutable_vector(self._x).SetFromVector(x)

    def _output(self, context, output: BasicVector):
        x = context.get_discrete_state(self._x).value()
        if context.get_time() - x[_T0] < 0.5 * self._dt:  # just sampled: hold the sample
            output.SetFromVector(x[_HELD])
            return
        measured, _ = imu_step(
            self._spec, x[_BIAS], self._k(x), self._ideal(context, x), self._seed, self._stream
        )
        output.SetFromVector(measured)


class EncoderSampler(LeafSystem):
    """`state` (the robot's [q; v]) → `measured_joint_positions`, `measured_joint_velocities`."""

    def __init__(
        self,
        nq: int,
        nv: int,
        q_index: np.ndarray,
        v_index: np.ndarray,
        spec: EncoderSpec,
        seed: int = 0,
        stream: int = 1,
    ):
        super().__init__()
        spec.check()
        self.set_name("encoder_sampler")
        self._spec, self._seed, self._stream = spec, int(seed), int(stream)
        self._qi, self._vi = np.asarray(q_index, int), nq + np.asarray(v_index, int)
        n = self._qi.size
        self._in = self.DeclareVectorInputPort("state", nq + nv)
        self.DeclareVectorOutputPort(
            MEASURED_JOINT_POSITIONS, n, lambda c, o: o.SetFromVector(self._measure(c)[0])
        )
        self.DeclareVectorOutputPort(
            MEASURED_JOINT_VELOCITIES, n, lambda c, o: o.SetFromVector(self._measure(c)[1])
        )

    def _measure(self, context):
        k = int(np.floor(context.get_time() * self._spec.rate_hz + 1e-6))
        s = self._in.Eval(context)
        return encoder_step(self._spec, s[self._qi], s[self._vi], k, self._seed, self._stream)


def add_ideal_imu(builder, plant, body, X_BS: RigidTransform) -> tuple[Accelerometer, Gyroscope]:
    """Drake's ideal `Accelerometer` and `Gyroscope` at X_BS on `body`, wired to the plant."""
    g_W = plant.gravity_field().gravity_vector()
    accel = builder.AddNamedSystem("imu_accelerometer", Accelerometer(body, X_BS, g_W))
    gyro = builder.AddNamedSystem("imu_gyroscope", Gyroscope(body, X_BS))
    for sensor in (accel, gyro):
        builder.Connect(plant.get_body_poses_output_port(), sensor.get_body_poses_input_port())
        builder.Connect(
            plant.get_body_spatial_velocities_output_port(), sensor.get_body_velocities_input_port()
        )
    builder.Connect(
        plant.get_body_spatial_accelerations_output_port(),
        accel.get_body_accelerations_input_port(),
    )
    return accel, gyro


def add_imu_sensors(
    builder,
    plant,
    instance,
    model,
    imu: ImuSpec | None = None,
    encoders: EncoderSpec | None = None,
    seed: int = 0,
    integrated: bool = True,
) -> dict:
    """The IMU (ideal Drake sensors + `ImuSampler`) and the encoders on a finalized `plant` in
    `builder`; returns {port name: OutputPort} for `SENSOR_PORTS` plus the ideal sensors'
    outputs as `ideal_specific_force` and `ideal_angular_rate` (sim only)."""
    imu, encoders = imu or ImuSpec(), encoders or EncoderSpec()
    body, X_BS = imu_mount(plant, instance)
    g_W = plant.gravity_field().gravity_vector()
    accel, gyro = add_ideal_imu(builder, plant, body, X_BS)
    X_base_S = base_to_imu(plant, instance, model.base_body)
    sampler = builder.AddSystem(
        ImuSampler(imu, X_base_S, g_W, model.nq, model.nv, seed, integrated=integrated)
    )
    builder.Connect(plant.get_state_output_port(instance), sampler.GetInputPort("state"))
    builder.Connect(accel.get_measurement_output_port(), sampler.GetInputPort("specific_force"))
    builder.Connect(gyro.get_measurement_output_port(), sampler.GetInputPort("angular_rate"))
    enc = builder.AddSystem(
        EncoderSampler(
            model.nq, model.nv, model.joint_q_indices, model.joint_v_indices, encoders, seed
        )
    )
    builder.Connect(plant.get_state_output_port(instance), enc.GetInputPort("state"))
    return {
        MEASURED_IMU: sampler.GetOutputPort(MEASURED_IMU),
        MEASURED_JOINT_POSITIONS: enc.GetOutputPort(MEASURED_JOINT_POSITIONS),
        MEASURED_JOINT_VELOCITIES: enc.GetOutputPort(MEASURED_JOINT_VELOCITIES),
        "ideal_specific_force": accel.get_measurement_output_port(),
        "ideal_angular_rate": gyro.get_measurement_output_port(),
    }
