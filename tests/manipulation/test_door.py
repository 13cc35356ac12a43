"""Door opening: the behaviour's law on its own (angle estimate, push direction, approach,
grasp dwell, the force PI, walking through) and the door model (SDF, spring, opening sense)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ForceElementIndex, RevoluteSpring

from alma.control.references import GRIPPER_MOTION, GRIPPER_WRENCH
from alma.manipulation.config import DoorOpeningConfig
from alma.manipulation.door import (
    APPROACH,
    CLOSING,
    GAVE_UP,
    PUSH,
    UNLOCK,
    WAIT,
    WALKED,
    WALKING,
    DoorOpeningCore,
    DoorState,
    door_angle,
    pack_state,
    push_direction,
    unpack_state,
)
from alma.manipulation.pose_integration import box_plus, pose_exp, pose_log
from alma.station.sim.door_model import DoorModel, door_sdf

MODELS = Path(__file__).resolve().parents[2] / "models"
X_WH = RigidTransform(
    RollPitchYaw(0, 0, 0.3), [1.0, -0.2, 0.85]
)  # a handle, push direction yawed 0.3 rad
CFG = DoorOpeningConfig(
    rate_hz=100.0,
    approach_start=0.5,
    grasp_dwell=0.2,
    speed_ramp=0.0,
    force_rate_limit=0.0,
    walk_start_angle_deg=10.0,
    walk_distance=1.0,
)


@pytest.mark.parametrize("theta", [0.0, 0.4, -1.2, 1.5])
def test_door_angle_is_the_gripper_yaw_since_the_grasp(theta):
    R0 = RollPitchYaw(0.2, -0.4, 1.0).ToRotationMatrix().matrix()
    R = RotationMatrix.MakeZRotation(theta).matrix() @ R0
    assert door_angle(R, R0) == pytest.approx(theta)
    lever = RotationMatrix.MakeXRotation(0.5).matrix()  # the handle turned in the grip
    assert door_angle(R @ lever, R0) == pytest.approx(theta)
    d = push_direction(np.array([1.0, 0.0]), theta)
    np.testing.assert_allclose(d, [math.cos(theta), math.sin(theta), 0.0])


def step(core, s, t, X_ref=None, X_WG=None, v=np.zeros(3), base=(0.0, 0.0, 0.0)):  # noqa: B008
    X_ref = X_ref if X_ref is not None else X_WG
    return core.step(s, t, X_ref, X_WG, v, base)


def test_waits_then_approaches_the_handle_at_limited_speed():
    core = DoorOpeningCore(CFG, X_WH)
    far = RigidTransform([0.5, 0.3, 0.9])
    s, cmd = step(core, DoorState(), 0.2, X_WG=far)
    assert s.phase == WAIT and not cmd.twist.any() and cmd.mode == GRIPPER_MOTION
    s, cmd = step(core, s, 0.6, X_WG=far)
    assert s.phase == APPROACH
    v = cmd.twist[3:]
    assert np.linalg.norm(v) == pytest.approx(CFG.approach_speed)
    e = X_WH.translation() - far.translation()
    np.testing.assert_allclose(v / np.linalg.norm(v), e / np.linalg.norm(e))
    assert np.linalg.norm(cmd.twist[:3]) == pytest.approx(
        0.5
    )  # 0.3 rad of yaw, saturated at 0.5 rad/s
    assert cmd.twist[2] > 0


def test_grasps_after_the_dwell_at_the_handle_and_starts_the_unlock():
    core = DoorOpeningCore(CFG, X_WH)
    s = DoorState(phase=APPROACH)
    s, _ = step(core, s, 1.0, X_WG=X_WH)
    assert s.phase == CLOSING
    s, _ = step(
        core, s, 1.1, X_WG=RigidTransform([1.05, -0.2, 0.85])
    )  # slipped away: approach again
    assert s.phase == APPROACH
    s, _ = step(core, s, 1.2, X_WG=X_WH)
    s, cmd = step(core, s, 1.3, X_WG=X_WH)
    assert s.phase == CLOSING and cmd.mode == GRIPPER_MOTION
    s, cmd = step(core, s, 1.41, X_WG=X_WH)
    assert s.phase == UNLOCK and cmd.mode == GRIPPER_WRENCH and s.t_unlock == 1.41
    np.testing.assert_allclose(s.R_WG0, X_WH.rotation().matrix())
    np.testing.assert_allclose(s.p_WG0, X_WH.translation())


def test_the_approach_servoes_the_measured_gripper_onto_the_handle():
    """The WBC leaves a steady offset (the measured gripper 1.5 cm low and 0.15 rad rolled from its
    reference): the reference's target absorbs it, and the measured gripper ends at the handle."""
    core = DoorOpeningCore(CFG, X_WH)
    offset = pose_exp(
        np.r_[0.15, 0.0, 0.0, 0.0, 0.0, -0.015]
    )  # X_ref⁻¹ X_WG, in the reference frame
    s, X_ref = DoorState(phase=APPROACH, t_approach=0.5), X_WH
    t = 0.5
    for _ in range(800):
        t += core.dt
        s, cmd = step(core, s, t, X_ref=X_ref, X_WG=X_ref @ offset)
        if s.phase == UNLOCK:
            break
        X_ref = box_plus(X_ref, cmd.twist, core.dt)
    assert s.phase == UNLOCK
    e = pose_log(X_WH.inverse() @ X_ref @ offset)  # the measured gripper at the handle
    assert (
        np.linalg.norm(e[3:]) < CFG.grasp_tolerance
        and np.linalg.norm(e[:3]) < CFG.grasp_angle_tolerance
    )


def test_gives_up_when_the_handle_stays_out_of_reach():
    core = DoorOpeningCore(DoorOpeningConfig(**{**CFG.__dict__, "approach_timeout": 3.0}), X_WH)
    far = RigidTransform([0.5, 0.3, 0.9])
    s, _ = step(core, DoorState(), 0.6, X_WG=far)
    s, cmd = step(core, s, 3.55, X_WG=far)
    assert s.phase == APPROACH and cmd.twist.any()
    s, cmd = step(core, s, 3.65, X_WG=far)
    assert s.phase == GAVE_UP and not cmd.twist.any() and cmd.mode == GRIPPER_MOTION
    assert not cmd.base_velocity.any() and not cmd.walk_gait


def test_the_state_vector_round_trips():
    s = DoorState(
        phase=CLOSING,
        t_phase=1.5,
        theta=0.2,
        walk=WALKING,
        walk_origin=(1.0, 2.0, 0.3),
        R_WG0=RotationMatrix.MakeZRotation(0.4).matrix(),
        offset=np.arange(6.0),
        error=-np.arange(6.0),
        t_approach=0.5,
        line_integral=0.1,
        t_unlock=1.0,
        t_unlocked=2.5,
        handle_turn=0.3,
        travel=0.02,
        p_WG0=(1.0, -0.2, 0.85),
    )
    back = unpack_state(pack_state(s))
    for k, v in s.__dict__.items():
        np.testing.assert_allclose(getattr(back, k), v)
    assert unpack_state(pack_state(DoorState())).error is None


def pushing(theta=0.0, t=2.0, **kw):
    core = DoorOpeningCore(DoorOpeningConfig(**{**CFG.__dict__, **kw}), X_WH)
    s = DoorState(phase=PUSH, t_push=t - 5.0, R_WG0=X_WH.rotation().matrix(), force=5.0)
    X = RigidTransform(RotationMatrix.MakeZRotation(theta) @ X_WH.rotation(), X_WH.translation())
    return core, s, X


def test_the_force_pushes_along_the_turned_normal_and_integrates_the_speed_error():
    core, s, X = pushing(theta=0.5)
    d = push_direction(core.d0, 0.5)
    forces = []
    t = 2.0
    for _ in range(50):  # the door does not move: the force builds up
        t += core.dt
        s, cmd = step(core, s, t, X_WG=X)
        forces.append(s.force)
        np.testing.assert_allclose(
            cmd.wrench[3:], -s.force * d, atol=1e-12
        )  # λ_G = the door's push back
        assert not cmd.wrench[:3].any()
    assert s.theta == pytest.approx(0.5)
    assert np.all(np.diff(forces) > 0) and s.v_des == pytest.approx(CFG.open_speed)
    # faster than desired: the force drops
    s2, _ = step(core, s, t + core.dt, X_WG=X, v=0.5 * d)
    assert s2.force < s.force


def test_the_force_saturates_without_winding_up():
    core, s, X = pushing()
    t = 2.0
    for _ in range(2000):
        t += core.dt
        s, _ = step(core, s, t, X_WG=X)
    assert s.force == pytest.approx(CFG.force_max)
    assert s.integral * CFG.force_ki < 2 * CFG.force_max  # it stopped integrating
    s, _ = step(core, s, t + core.dt, X_WG=X, v=np.r_[push_direction(core.d0, 0.0)[:2], 0] * 1.0)
    assert s.force < CFG.force_max  # leaves the limit at once


def test_desired_speed_tapers_to_zero_at_the_target_angle():
    core, s, _ = pushing()
    target = math.radians(CFG.target_angle_deg)
    for theta, expected in (
        (0.3, CFG.open_speed),
        (target - math.radians(7.5), CFG.open_speed / 2),
        (target, 0.0),
    ):
        s.theta = theta
        assert core.desired_speed(3.0, s) == pytest.approx(expected)
    s.theta = -target  # the other hinge side
    assert core.desired_speed(3.0, s) == 0.0


def test_walks_forward_on_its_line_past_the_start_angle_then_stops():
    core, s, X0 = pushing(theta=math.radians(5.0))
    s, cmd = step(core, s, 2.0, X_WG=X0, base=(0.0, 0.0, 0.0))
    assert s.walk == 0 and not cmd.walk_gait
    X = RigidTransform(
        RotationMatrix.MakeZRotation(math.radians(12.0)) @ X_WH.rotation(), X_WH.translation()
    )
    s, cmd = step(core, s, 2.01, X_WG=X, base=(0.0, 0.0, 0.0))
    assert s.walk == WALKING and cmd.walk_gait and cmd.base_velocity[0] == CFG.walk_speed
    s, cmd = step(core, s, 2.02, X_WG=X, base=(0.5, -0.1, 0.05))  # pushed right and turned left
    assert cmd.base_velocity[1] > 0 and cmd.base_velocity[2] < 0
    s, cmd = step(core, s, 2.03, X_WG=X, base=(1.01, 0.0, 0.0))
    assert s.walk == WALKED and not cmd.walk_gait and not cmd.base_velocity.any()


def test_bad_handle_and_settings_are_refused():
    with pytest.raises(ValueError, match="vertical"):
        DoorOpeningCore(CFG, RigidTransform(RollPitchYaw(0, math.pi / 2, 0), [1, 0, 1]))
    with pytest.raises(ValueError, match="force_min"):
        DoorOpeningCore(DoorOpeningConfig(force_min=50.0, force_max=40.0), X_WH)


def test_shipped_door_model_is_the_generated_default():
    assert (MODELS / "door.sdf").read_text() == door_sdf(DoorModel())


def door_plant(d: DoorModel):
    plant = MultibodyPlant(0.001)
    (instance,) = Parser(plant).AddModelsFromString(door_sdf(d), "sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("frame", instance))
    plant.Finalize()
    return plant


@pytest.mark.parametrize("hinge", ["left", "right"])
def test_door_opens_away_from_the_robot_on_a_spring(hinge):
    d = DoorModel(width=1.1, hinge=hinge, hinge_stiffness=7.0, hinge_damping=1.5)
    plant = door_plant(d)
    joint = plant.GetJointByName("hinge")
    assert joint.default_damping() == pytest.approx(1.5)
    elements = [
        plant.get_force_element(ForceElementIndex(i)) for i in range(plant.num_force_elements())
    ]
    springs = {e.joint().name(): e for e in elements if isinstance(e, RevoluteSpring)}
    assert sorted(springs) == ["handle_hinge", "hinge"]  # the door's and the handle's
    assert springs["hinge"].default_stiffness() == pytest.approx(7.0)
    assert springs["handle_hinge"].default_stiffness() == pytest.approx(d.handle_stiffness)
    ctx = plant.CreateDefaultContext()
    handle = plant.GetFrameByName("handle")
    p0 = handle.CalcPoseInWorld(ctx).translation()
    side = 1.0 if hinge == "left" else -1.0
    np.testing.assert_allclose(
        p0,
        [
            -(d.thickness / 2 + d.handle_standoff),
            side * (d.width / 2 - (d.width - d.handle_inset)),
            d.handle_height,
        ],
    )
    joint.set_angle(ctx, 0.4)
    X = handle.CalcPoseInWorld(ctx)
    assert X.translation()[0] > p0[0] + 0.3  # opens towards +x
    hinge_axis = np.array([0.0, side * d.width / 2])
    assert np.linalg.norm(X.translation()[:2] - hinge_axis) == pytest.approx(d.handle_radius)
    # the handle's x axis (the push direction) turns with the door: the controller's angle estimate
    assert abs(door_angle(X.rotation().matrix(), np.eye(3))) == pytest.approx(0.4)
    assert joint.position_lower_limits()[0] == 0.0


def test_door_model_problems():
    assert DoorModel().problems() == []
    assert [k for k, _ in DoorModel(width=-1, hinge="up", handle_inset=2.0).problems()] == [
        "width",
        "hinge",
        "handle_inset",
    ]
