"""The sim side's IMU and encoders (`alma/station/sim/imu_sensors.py`): Drake's ideal sensors on
ANYmal B's imu_link, the sampler's error model, its timing and its Context."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, ZeroOrderHold

from alma.common.so3 import matrix_from_wxyz, rodrigues
from alma.robot.model import RobotModel, add_robot
from alma.robot.sensor_models import ImuSpec, imu_turn_on_bias
from alma.station.sim.imu_sensors import (
    MEASURED_IMU,
    MEASURED_JOINT_POSITIONS,
    add_ideal_imu,
    add_imu_sensors,
    base_to_imu,
    imu_mount,
)

G = 9.81
R_BS = np.diag([-1.0, 1.0, -1.0])
P_BS = np.array([0.038, 0.06245, 0.1837])


def _plant(time_step: float, weld_base: bool):
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=time_step), builder)
    instance, urdf = add_robot(plant)
    if weld_base:
        plant.WeldFrames(
            plant.world_frame(), plant.GetFrameByName("base", instance), RigidTransform([0, 0, 1.0])
        )
    plant.Finalize()
    return builder, plant, instance, urdf


def test_the_imu_frame_is_anymal_b_imu_link_upside_down(robot):
    plant, instance, model = robot
    X_BS = base_to_imu(plant, instance, model.base_body)
    np.testing.assert_allclose(X_BS.translation(), [0.038, 0.06245, 0.1837], atol=1e-9)
    np.testing.assert_allclose(X_BS.rotation().matrix(), np.diag([-1.0, 1.0, -1.0]), atol=1e-9)


@pytest.mark.parametrize("upside_down", [True, False])
def test_ideal_sensors_at_rest_read_g_up(upside_down):
    builder, plant, instance, _ = _plant(0.0, weld_base=True)
    body, X_BS = imu_mount(plant, instance)
    if not upside_down:  # a sensor frame aligned with the world
        X_BS = X_BS @ RigidTransform(
            RotationMatrix.MakeYRotation(np.pi)
        )  # imu_link is rpy (0, π, 0)
    accel, gyro = add_ideal_imu(builder, plant, body, X_BS)
    builder.ExportInput(plant.get_actuation_input_port(), "u")
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    diagram.GetInputPort("u").FixValue(ctx, np.zeros(18))
    f = accel.get_measurement_output_port().Eval(accel.GetMyContextFromRoot(ctx))
    w = gyro.get_measurement_output_port().Eval(gyro.GetMyContextFromRoot(ctx))
    np.testing.assert_allclose(f, [0, 0, -G if upside_down else G], atol=1e-9)
    np.testing.assert_allclose(w, 0.0, atol=1e-12)


def _free_fall(spec: ImuSpec, seconds: float, seed: int = 0, w0=(0.0, 0.0, 0.5)):
    """The robot floating in free fall; logs as a discrete 400 Hz reader sees them (holds at t_k)."""
    builder, plant, instance, urdf = _plant(0.001, weld_base=False)
    model = RobotModel.from_plant(plant, instance, urdf)
    ports = add_imu_sensors(builder, plant, instance, model, spec, seed=seed)
    ports["state"] = plant.get_state_output_port(instance)
    logs = {}
    for name in (MEASURED_IMU, MEASURED_JOINT_POSITIONS, "ideal_specific_force", "state"):
        zoh = builder.AddSystem(
            ZeroOrderHold(1.0 / spec.rate_hz, ports[name].size())
        )  # a reader at t_k
        builder.Connect(ports[name], zoh.get_input_port())
        logs[name] = LogVectorOutput(zoh.get_output_port(), builder, 1.0 / spec.rate_hz)
    builder.ExportInput(plant.get_actuation_input_port(), "u")
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    diagram.GetInputPort("u").FixValue(ctx, np.zeros(18))
    pc = plant.GetMyMutableContextFromRoot(ctx)
    x0 = np.r_[
        model.q_nominal + np.r_[np.zeros(6), 3.0, np.zeros(18)], w0, 1.0, 0.0, 0.0, np.zeros(18)
    ]
    plant.SetPositionsAndVelocities(pc, instance, x0)
    sim.AdvanceTo(seconds)
    # a hold's log at t_{k+1} shows what it sampled at t_k
    return (
        {k: log.FindLog(ctx).data()[:, 1:].T for k, log in logs.items()},
        diagram,
        plant,
        instance,
        x0,
    )


def _imu_velocity(x: np.ndarray):
    """(v_WS, R_WS) of the IMU frame from the robot's state."""
    R_WB = matrix_from_wxyz(x[0:4])
    return x[28:31] + np.cross(x[25:28], R_WB @ P_BS), R_WB @ R_BS


def test_integrating_the_sampled_imu_gives_the_velocity_a_reader_sees():
    logs, *_ = _free_fall(ImuSpec().scaled(0.0, 0.0), 0.2, w0=(0.3, -0.2, 0.5))
    imu, X = logs[MEASURED_IMU], logs["state"]
    v, _ = _imu_velocity(X[0])
    err = []
    for k in range(1, len(X)):
        _, R_prev = _imu_velocity(X[k - 1])
        v = v + (R_prev @ imu[k, :3] + [0, 0, -G]) * (1 / 400)
        err.append(v - _imu_velocity(X[k])[0])
    err = np.array(err)
    # the first interval may span one plant step more; after it every increment is the plant's
    np.testing.assert_allclose(err[1:] - err[0], 0.0, atol=1e-9)
    assert np.abs(err[0]).max() <= 1.01 * G * 0.001
    # the rates likewise: R_{k-1} Exp(ω̄_k Δt) = R_k
    for k in range(2, len(X)):
        np.testing.assert_allclose(
            _imu_velocity(X[k - 1])[1] @ rodrigues(imu[k, 3:] / 400),
            _imu_velocity(X[k])[1],
            atol=1e-9,
        )
    # the ideal Drake accelerometer: 0 in free fall (the rotation's centripetal term aside)
    assert np.abs(logs["ideal_specific_force"][2:]).max() < 0.05


def test_the_imu_carries_the_turn_on_bias_and_is_reproducible():
    spec = ImuSpec()
    a, *_ = _free_fall(spec, 0.1, seed=4, w0=(0, 0, 0))
    b, *_ = _free_fall(spec, 0.1, seed=4, w0=(0, 0, 0))
    c, *_ = _free_fall(spec, 0.1, seed=5, w0=(0, 0, 0))
    assert np.array_equal(a[MEASURED_IMU], b[MEASURED_IMU])
    assert not np.array_equal(a[MEASURED_IMU], c[MEASURED_IMU])
    m = a[MEASURED_IMU][
        2:42
    ]  # 2 + 3 plant steps per pair of samples: pairs average the free fall out
    pairs = 0.5 * (m[0::2] + m[1::2])
    b0 = imu_turn_on_bias(spec, 4)
    np.testing.assert_allclose(
        pairs.mean(axis=0), b0, atol=4 * spec.white_sigma.max() / np.sqrt(len(pairs))
    )


def test_two_contexts_of_one_diagram_share_nothing():
    spec = ImuSpec()
    _, diagram, plant, instance, x0 = _free_fall(spec, 0.01, seed=2)
    sampler = diagram.GetSubsystemByName("imu_sampler")
    sims = []
    for _ in range(2):
        sim = Simulator(diagram)
        ctx = sim.get_mutable_context()
        diagram.GetInputPort("u").FixValue(ctx, np.zeros(18))
        pc = plant.GetMyMutableContextFromRoot(ctx)
        plant.SetPositionsAndVelocities(pc, instance, x0)
        sims.append(sim)
    outs = [[], []]
    for t in np.arange(1, 21) * 0.0025:  # stepped interleaved
        for sim, out in zip(sims, outs):
            sim.AdvanceTo(t)
            out.append(
                sampler.GetOutputPort(MEASURED_IMU)
                .Eval(sampler.GetMyContextFromRoot(sim.get_context()))
                .copy()
            )
    assert np.array_equal(np.array(outs[0]), np.array(outs[1]))


def test_encoders_read_the_joints_quantised():
    logs, *_ = _free_fall(ImuSpec(), 0.02)
    q = logs[MEASURED_JOINT_POSITIONS]
    res = 2 * np.pi / 2**17
    np.testing.assert_allclose(q / res, np.round(q / res), atol=1e-6)
