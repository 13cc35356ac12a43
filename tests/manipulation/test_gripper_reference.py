"""The GripperReference LeafSystem with FixValue inputs: twist integration at its rate, frame
switches without a jump, trajectory following, wrench mode, and rejected (NaN) inputs."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.analysis import Simulator

from alma.control.references import PORT_SIZES
from alma.manipulation.gripper_reference import GripperReference
from alma.manipulation.gripper_trajectory import GripperTrajectory, GripperWaypoint
from alma.manipulation.pose_integration import box_plus, pose_from_vector

RATE = 400.0
DT = 1.0 / RATE


def robot_state(model, t: float = 0.0, base_twist=np.zeros(6)):
    """The nominal pose, the base moving with a constant twist (ω_WB, v_WB in W) for t seconds."""
    q, v = model.q_nominal.copy(), np.zeros(model.nv)
    X = box_plus(
        RigidTransform(RotationMatrix(), q[4:7]), base_twist, t
    )  # R0 = identity in the SRDF pose
    quat = X.rotation().ToQuaternion()
    q[0:4], q[4:7] = [quat.w(), quat.x(), quat.y(), quat.z()], X.translation()
    v[0:6] = base_twist
    return np.concatenate([q, v])


def rodrigues(theta) -> np.ndarray:
    """exp([θ]×) in closed form, independent of Drake's AngleAxis."""
    a = np.linalg.norm(theta)
    K = np.array([[0, -theta[2], theta[1]], [theta[2], 0, -theta[0]], [-theta[1], theta[0], 0]]) / a
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


def measured_X_WG(robot, x) -> RigidTransform:
    plant, _, model = robot
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, x[: model.nq])
    return plant.GetFrameByName(model.gripper_frame).CalcPoseInWorld(context)


def make(robot, x, **kwargs):
    system = GripperReference(RATE, **kwargs)
    sim = Simulator(system)
    context = sim.get_mutable_context()
    system.GetInputPort("estimated_state").FixValue(context, x)
    return system, sim, context


def ref_pose(system, context) -> RigidTransform:
    return pose_from_vector(system.GetOutputPort("gripper_ref").Eval(context)[:7])


def advance_ticks(sim, k: int):
    """Runs the updates at ticks 0 … k (t_k = k Δt) and stops between t_k and t_{k+1}."""
    sim.AdvanceTo(k * DT + DT / 2)


def test_ports_match_the_wbc_contract(robot):
    _, _, model = robot
    system, _, context = make(robot, robot_state(model))
    assert system.GetInputPort("estimated_state").size() == model.nq + model.nv
    for name in ("gripper_ref", "gripper_wrench_ref", "gripper_mode"):
        assert system.GetOutputPort(name).size() == PORT_SIZES[name]
    sizes = {"twist_command": 6, "frame_command": 1, "mode_command": 1, "wrench_command": 6}
    for name, size in sizes.items():
        assert system.GetInputPort(name).size() == size
    assert system.GetOutputPort("status").size() == 3


def test_starts_at_the_measured_gripper_pose_and_holds_without_commands(robot):
    _, _, model = robot
    x = robot_state(model)
    system, sim, context = make(robot, x)
    X_WG = measured_X_WG(robot, x)
    assert ref_pose(system, context).IsNearlyEqualTo(X_WG, 1e-12)  # before initialization, too
    sim.Initialize()
    advance_ticks(sim, 40)
    out = system.GetOutputPort("gripper_ref").Eval(context)
    assert pose_from_vector(out[:7]).IsNearlyEqualTo(X_WG, 1e-12)
    np.testing.assert_array_equal(out[7:], np.zeros(12))
    assert system.GetOutputPort("gripper_mode").Eval(context)[0] == 0
    np.testing.assert_array_equal(
        system.GetOutputPort("gripper_wrench_ref").Eval(context), np.zeros(6)
    )


def test_constant_twist_in_I_integrates_exactly_at_the_rate(robot):
    _, _, model = robot
    X0 = RigidTransform(RollPitchYaw(0.2, 0.1, -0.3), [0.5, 0.0, 0.6])
    system, sim, context = make(robot, robot_state(model), initial_pose=X0)
    w = np.array([0.3, -0.6, 0.9, 0.1, 0.05, -0.02])
    system.GetInputPort("twist_command").FixValue(context, w)
    sim.Initialize()
    k = 321
    advance_ticks(sim, k)
    # p_k = p_0 ⊞ (k Δt) w: the command read at tick 0 has been held for k periods.
    T = k * DT
    R = RotationMatrix(rodrigues(T * w[:3])) @ X0.rotation()
    expected = RigidTransform(R, X0.translation() + T * w[3:])
    out = system.GetOutputPort("gripper_ref").Eval(context)
    assert pose_from_vector(out[:7]).IsNearlyEqualTo(expected, 1e-12)
    np.testing.assert_allclose(out[7:13], w)
    np.testing.assert_array_equal(out[13:19], np.zeros(6))


def _drive(system, sim, context, model, base_twist, ticks, frame_at=None):
    """Steps the moving base tick by tick; frame_at: {tick: frame} switches. Returns the world
    reference pose after each tick."""
    poses = []
    for k in range(ticks):
        system.GetInputPort("estimated_state").FixValue(
            context, robot_state(model, k * DT, base_twist)
        )
        if frame_at and k in frame_at:
            system.GetInputPort("frame_command").FixValue(context, [frame_at[k]])
        advance_ticks(sim, k)
        poses.append(ref_pose(system, context))
    return poses


def test_frame_switches_do_not_jump_the_commanded_world_pose(robot):
    _, _, model = robot
    base_twist = np.array([0.1, -0.2, 0.5, 0.4, 0.1, -0.05])
    system, sim, context = make(robot, robot_state(model))
    system.GetInputPort("frame_command").FixValue(context, [0])
    sim.Initialize()
    poses = _drive(system, sim, context, model, base_twist, 120, {40: 1, 80: 0})
    X0 = poses[0]
    for k in range(40):  # in I with no twist: fixed in the world while the base moves
        assert poses[k].IsNearlyEqualTo(X0, 1e-12)
    # the switch to B at tick 40 keeps the pose of tick 39, then G rides with the base
    X_WB40 = pose_from_vector(
        np.concatenate(
            [
                robot_state(model, 40 * DT, base_twist)[4:7],
                robot_state(model, 40 * DT, base_twist)[0:4],
            ]
        )
    )
    X_BG = X_WB40.inverse() @ X0
    for k in range(40, 81):  # tick 80 still uses B: the switch back re-expresses that pose
        x = robot_state(model, k * DT, base_twist)
        X_WB = pose_from_vector(np.concatenate([x[4:7], x[0:4]]))
        assert poses[k].IsNearlyEqualTo(X_WB @ X_BG, 1e-12)
    assert poses[40].IsNearlyEqualTo(X0, 1e-12)
    # back to I at tick 80: the pose of tick 80 is kept from then on
    for k in range(80, 120):
        assert poses[k].IsNearlyEqualTo(poses[79 + 1], 1e-12)
    status = system.GetOutputPort("status").Eval(context)
    assert status[0] == 0 and status[2] == 0
    # the world twist while in B is the base's rigid-body motion at G
    x = robot_state(model, 120 * DT, base_twist)
    system.GetInputPort("estimated_state").FixValue(context, x)
    system.GetInputPort("frame_command").FixValue(context, [1])
    advance_ticks(sim, 120)
    ref = system.GetOutputPort("gripper_ref").Eval(context)
    r = ref[:3] - x[4:7]
    np.testing.assert_allclose(ref[7:10], base_twist[:3], atol=1e-12)
    np.testing.assert_allclose(ref[10:13], base_twist[3:] + np.cross(base_twist[:3], r), atol=1e-12)


def test_twist_in_B_moves_the_gripper_relative_to_the_base(robot):
    _, _, model = robot
    base_twist = np.array([0.0, 0.0, 0.4, 0.3, 0.0, 0.0])
    system, sim, context = make(robot, robot_state(model), frame="B")
    w_B = np.array([0.0, 0.5, 0.0, 0.0, 0.0, 0.1])
    system.GetInputPort("twist_command").FixValue(context, w_B)
    sim.Initialize()
    X_WG0 = measured_X_WG(robot, robot_state(model))
    poses = _drive(system, sim, context, model, base_twist, 100)
    x = robot_state(model, 99 * DT, base_twist)
    X_WB = pose_from_vector(np.concatenate([x[4:7], x[0:4]]))
    X_WB0 = pose_from_vector(np.concatenate([robot_state(model)[4:7], robot_state(model)[0:4]]))
    expected = X_WB @ box_plus(X_WB0.inverse() @ X_WG0, w_B, 99 * DT)
    assert poses[-1].IsNearlyEqualTo(expected, 1e-12)


def test_follows_a_relative_trajectory_then_resumes_twist_integration(robot):
    _, _, model = robot
    waypoints = [
        GripperWaypoint(0.1, [0, 0, 0]),
        GripperWaypoint(0.4, [0.05, 0.02, -0.1], [0, 15, 0]),
        GripperWaypoint(0.6, [0.1, 0.0, -0.05], [0, 0, 20]),
    ]
    traj = GripperTrajectory.from_waypoints(waypoints, frame="I", relative=True)
    x = robot_state(model)
    system, sim, context = make(robot, x, trajectory=traj)
    sim.Initialize()
    X0 = measured_X_WG(robot, x)
    for k in range(0, 241, 8):
        advance_ticks(sim, k)
        expected = traj.evaluate(k * DT, X0) if k * DT >= 0.1 else None
        out = system.GetOutputPort("gripper_ref").Eval(context)
        if expected is None:
            assert pose_from_vector(out[:7]).IsNearlyEqualTo(X0, 1e-12)
        else:
            assert pose_from_vector(out[:7]).IsNearlyEqualTo(expected.X, 1e-12)
            np.testing.assert_allclose(out[7:13], expected.V, atol=1e-12)
            np.testing.assert_allclose(out[13:19], expected.A, atol=1e-12)
        phase = system.GetOutputPort("status").Eval(context)[1]
        assert phase == (0 if k * DT < 0.1 else 1 if k * DT < 0.6 else 2)
    end = traj.evaluate(0.6, X0).X
    w = np.array([0, 0, 0, 0.0, 0.0, 0.2])
    system.GetInputPort("twist_command").FixValue(context, w)
    advance_ticks(sim, 241 + 10)  # tick 241 reads the twist, ticks 242 … 251 integrate it
    assert ref_pose(system, context).IsNearlyEqualTo(box_plus(end, w, 10 * DT), 1e-12)


def test_wrench_mode_passes_the_wrench_and_follows_the_measured_pose(robot):
    _, _, model = robot
    x = robot_state(model)
    X0 = RigidTransform(RollPitchYaw(0.0, 0.4, 0.0), [0.7, 0.1, 0.5])  # away from the measured pose
    system, sim, context = make(robot, x, initial_pose=X0)
    system.GetInputPort("mode_command").FixValue(context, [1])
    wrench = np.array([0, 0, 1.0, -30.0, 5.0, 0.0])
    system.GetInputPort("wrench_command").FixValue(context, wrench)
    system.GetInputPort("twist_command").FixValue(context, np.ones(6))  # ignored in wrench mode
    sim.Initialize()
    advance_ticks(sim, 5)
    assert system.GetOutputPort("gripper_mode").Eval(context)[0] == 1
    np.testing.assert_array_equal(system.GetOutputPort("gripper_wrench_ref").Eval(context), wrench)
    out = system.GetOutputPort("gripper_ref").Eval(context)
    assert pose_from_vector(out[:7]).IsNearlyEqualTo(measured_X_WG(robot, x), 1e-12)
    np.testing.assert_array_equal(out[7:], np.zeros(12))
    # back to motion with no twist: held where the gripper was, no jump back to X0
    system.GetInputPort("mode_command").FixValue(context, [0])
    system.GetInputPort("twist_command").FixValue(context, np.zeros(6))
    advance_ticks(sim, 10)
    assert ref_pose(system, context).IsNearlyEqualTo(measured_X_WG(robot, x), 1e-12)


def test_nan_inputs_hold_the_reference_and_are_counted(robot):
    _, _, model = robot
    system, sim, context = make(robot, robot_state(model), frame="B")
    sim.Initialize()
    advance_ticks(sim, 4)
    held = system.GetOutputPort("gripper_ref").Eval(context).copy()
    system.GetInputPort("twist_command").FixValue(context, [np.nan, 0, 0, 0.1, 0, 0])
    system.GetInputPort("wrench_command").FixValue(context, np.full(6, np.nan))
    system.GetInputPort("frame_command").FixValue(context, [7.0])
    advance_ticks(sim, 14)
    out = system.GetOutputPort("gripper_ref").Eval(context)
    np.testing.assert_allclose(out, held, atol=1e-14)
    assert np.all(np.isfinite(system.GetOutputPort("gripper_wrench_ref").Eval(context)))
    status = system.GetOutputPort("status").Eval(context)
    assert status[0] == 1 and status[2] == 10
    # a non-finite estimated state: the last finite base pose is used, the output stays finite
    x = robot_state(model)
    x[4] = np.nan
    system.GetInputPort("estimated_state").FixValue(context, x)
    advance_ticks(sim, 20)
    out = system.GetOutputPort("gripper_ref").Eval(context)
    assert np.all(np.isfinite(out))
    np.testing.assert_allclose(out, held, atol=1e-14)


def test_nan_state_at_start_without_a_pose_is_a_clear_error(robot):
    _, _, model = robot
    x = robot_state(model)
    x[0] = np.nan
    system, sim, _ = make(robot, x)
    with pytest.raises(RuntimeError, match="not finite at initialization"):
        sim.Initialize()
    with pytest.raises(ValueError, match="rate_hz"):
        GripperReference(0.0)
