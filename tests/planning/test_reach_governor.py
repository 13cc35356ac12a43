"""`ReachGovernor`, the LeafSystem: the arm's geometry it reads off the model, its ports, its
state in the Context, the schedule passed through while within reach and stopped beyond."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from alma.common.layouts import REACH_GOVERNOR_STATE as STATE
from alma.planning.config import Locomotion, ReachLimit, VelocityCommand
from alma.planning.reach_governor import ReachGovernor, arm_reach
from alma.robot.model import load_robot_model


def _gripper_pose(plant, model, q):
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q)
    X = plant.GetFrameByName(model.gripper_frame).CalcPoseInWorld(ctx)
    return X


def test_arm_reach_is_the_wrist_centre_and_the_stretched_elbow():
    plant, _, model = load_robot_model()
    arm = arm_reach(plant, model)
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, model.q_nominal)
    X_G = plant.GetFrameByName(model.gripper_frame).CalcPoseInWorld(ctx)
    X_B = plant.GetBodyByName(model.base_body).body_frame().CalcPoseInWorld(ctx)
    j = [plant.GetJointByName(n).frame_on_child() for n in model.arm_joints]
    p = [f.CalcPoseInWorld(ctx).translation() for f in j]
    # the last three axes meet at joint 5's origin (the Jaco2's spherical wrist)
    np.testing.assert_allclose(X_G @ arm.w_G, p[4], atol=1e-9)
    np.testing.assert_allclose(X_B @ arm.s_B, p[1], atol=1e-12)
    assert arm.reach == pytest.approx(np.linalg.norm(p[2] - p[1]) + np.linalg.norm(p[4] - p[2]))
    assert 0.6 < arm.reach < 0.8  # the Jaco2's upper arm 0.41 m, forearm to the wrist ~0.31 m


def _governor_context(base_offset, margin=0.08):
    plant, _, model = load_robot_model()
    config = Locomotion(
        gait="trot",
        commands=[VelocityCommand(t=0.0, vy=-0.2)],
        reach_limit=ReachLimit(margin=margin),
    )
    gov = ReachGovernor(config)
    ctx = gov.CreateDefaultContext()
    X_G = _gripper_pose(plant, model, model.q_nominal)
    q = model.q_nominal.copy()
    q[4:7] += base_offset  # the base moved, the gripper held where it started
    gov.GetInputPort("estimated_state").FixValue(ctx, np.concatenate([q, np.zeros(model.nv)]))
    ref = np.zeros(19)
    ref[:3] = X_G.translation()
    ref[3:7] = X_G.rotation().ToQuaternion().wxyz()
    gov.GetInputPort("gripper_ref").FixValue(ctx, ref)
    return gov, ctx


def test_within_reach_the_schedule_passes_and_beyond_the_base_stops():
    gov, ctx = _governor_context(np.zeros(3))
    far_gov, far = _governor_context(np.array([0.0, -0.6, 0.0]))
    for g, c in ((gov, ctx), (far_gov, far)):
        Simulator(g, c).AdvanceTo(0.05)
    np.testing.assert_allclose(gov.GetOutputPort("base_velocity_command").Eval(ctx), [0, -0.2, 0])
    d = STATE.view(gov.GetOutputPort("diagnostics").Eval(ctx))
    assert d["scale"][0] == 1.0 and d["first_limited_s"][0] == -1.0
    assert d["limit_outer"][0] == pytest.approx(gov.params.arm.reach - 0.08)
    # 0.6 m to the right, |SW| = 0.70 m > the band's 0.64: going farther right stops at once
    d = STATE.view(far_gov.GetOutputPort("diagnostics").Eval(far))
    assert d["distance"][0] > d["limit_outer"][0]
    np.testing.assert_array_equal(far_gov.GetOutputPort("base_velocity_command").Eval(far), 0.0)
    assert 0.0 <= d["first_limited_s"][0] <= 0.01 and d["limited_time_s"][0] > 0.0


def test_the_gripper_held_in_B_is_not_limited_and_bad_input_stops():
    gov, ctx = _governor_context(np.array([0.0, -0.6, 0.0]))
    gov.GetInputPort("gripper_status").FixValue(ctx, [1.0, 2.0, 0.0])  # frame B
    Simulator(gov, ctx).AdvanceTo(0.02)
    np.testing.assert_allclose(gov.GetOutputPort("base_velocity_command").Eval(ctx), [0, -0.2, 0])
    gov.GetInputPort("base_velocity_command").FixValue(ctx, [np.nan, 0.0, 0.0])
    Simulator(gov, ctx).AdvanceTo(0.04)
    np.testing.assert_array_equal(gov.GetOutputPort("base_velocity_command").Eval(ctx), 0.0)
    assert STATE.view(gov.GetOutputPort("diagnostics").Eval(ctx))["rejected_ticks"][0] > 0


def test_a_band_the_arm_cannot_hold_is_a_clear_error():
    with pytest.raises(ValueError, match="reach_limit"):
        ReachGovernor(Locomotion(reach_limit=ReachLimit(margin=0.3, inner_reach=0.2)))
