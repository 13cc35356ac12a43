"""The door's unlock phase: the planned wrench, the unlock seen in the measured gripper (the handle
turned, or the door moving), DOOR_STUCK on a timeout, the hand-over to PUSH; and the simulated
latch (a lever handle on the leaf, the leaf held until the handle turns past its unlock angle)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph,
    ExternallyAppliedSpatialForce,
    MultibodyPlant,
)
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource

from alma.control.references import GRIPPER_MOTION, GRIPPER_WRENCH
from alma.manipulation import door_unlock as unlock
from alma.manipulation.config import DoorOpeningConfig
from alma.manipulation.door import DOOR_STUCK, PUSH, UNLOCK, DoorOpeningCore, DoorState
from alma.station.sim.door_latch import DoorLatch, latch_next, latch_torque
from alma.station.sim.door_model import DoorModel, door_sdf

X_WH = RigidTransform(RollPitchYaw(0, 0, 0.3), [1.0, -0.2, 0.85])
CFG = DoorOpeningConfig(rate_hz=100.0, unlock_ramp=1.0, unlock_timeout=3.0, force_rate_limit=0.0)
D0 = np.array([math.cos(0.3), math.sin(0.3)])


def unlocking(**kw):
    core = DoorOpeningCore(DoorOpeningConfig(**{**CFG.__dict__, **kw}), X_WH)
    s = DoorState(
        phase=UNLOCK, t_unlock=1.0, R_WG0=X_WH.rotation().matrix(), p_WG0=tuple(X_WH.translation())
    )
    return core, s


def at(turn=0.0, travel=0.0) -> RigidTransform:
    """The gripper on the handle turned by `turn` about its x axis and moved `travel` along d₀."""
    R = X_WH.rotation() @ RotationMatrix.MakeXRotation(turn)
    return RigidTransform(R, X_WH.translation() + travel * np.r_[D0, 0.0])


def test_the_planned_wrench_ramps_to_down_and_towards_the_door():
    core, s = unlocking()
    for t, a in ((1.0, 0.0), (1.5, 0.5), (2.0, 1.0), (2.9, 1.0)):
        s, cmd = core.step(s, t, X_WH, at(), np.zeros(3), (0.0, 0.0, 0.0))
        assert s.phase == UNLOCK and cmd.mode == GRIPPER_WRENCH
        F = a * np.r_[CFG.unlock_force_lateral * D0, -CFG.unlock_force_down]  # gripper on handle
        np.testing.assert_allclose(cmd.wrench, np.r_[0.0, 0.0, 0.0, -F], atol=1e-12)
        assert not cmd.twist.any() and not cmd.walk_gait


@pytest.mark.parametrize(
    "turn_deg, travel, seen",
    [
        (0.0, 0.0, False),
        (29.0, 0.009, False),
        (31.0, 0.0, True),
        (-31.0, 0.0, True),
        (2, 0.011, True),
    ],
)
def test_the_unlock_is_seen_in_the_measured_gripper(turn_deg, travel, seen):
    core, s = unlocking()
    s, cmd = core.step(s, 2.2, X_WH, at(math.radians(turn_deg), travel), np.zeros(3), (0, 0, 0))
    assert (s.phase == PUSH) is seen and cmd.mode == GRIPPER_WRENCH
    assert s.handle_turn == pytest.approx(math.radians(abs(turn_deg)))
    assert s.travel == pytest.approx(travel)
    if seen:
        assert s.t_unlocked == s.t_push == 2.2
        assert s.force == pytest.approx(CFG.unlock_force_lateral)  # PUSH goes on from it
        # the downward push is released over `unlock_release`, the horizontal one is PUSH's
        assert cmd.wrench[5] == pytest.approx(CFG.unlock_force_down)
        s, cmd = core.step(s, 2.2 + CFG.unlock_release / 2, X_WH, at(), np.zeros(3), (0, 0, 0))
        assert cmd.wrench[5] == pytest.approx(CFG.unlock_force_down / 2)
        s, cmd = core.step(s, 2.3 + CFG.unlock_release, X_WH, at(), np.zeros(3), (0, 0, 0))
        assert cmd.wrench[5] == 0.0 and s.phase == PUSH


def test_push_goes_on_from_the_planned_wrench_at_the_unlock():
    core, s = unlocking()
    s, cmd = core.step(s, 1.5, X_WH, at(travel=0.02), np.zeros(3), (0, 0, 0))  # half-way up
    # the PI is seeded with the lateral push then (its integral at (f − f_ff)/K_i, ≥ 0)
    assert s.phase == PUSH
    assert s.force == pytest.approx(max(CFG.unlock_force_lateral / 2, CFG.force_feedforward))
    assert cmd.wrench[5] == pytest.approx(CFG.unlock_force_down / 2)


def test_a_handle_that_does_not_turn_ends_in_door_stuck_and_lets_go():
    core, s = unlocking()
    X_ref = at(math.radians(5.0))  # the stiff handle barely turned
    s, cmd = core.step(s, 3.99, X_ref, X_ref, np.zeros(3), (0, 0, 0))
    assert s.phase == UNLOCK
    s, cmd = core.step(s, 4.0, X_ref, X_ref, np.zeros(3), (0, 0, 0))
    assert s.phase == DOOR_STUCK and cmd.mode == GRIPPER_MOTION and not cmd.wrench.any()
    assert cmd.twist[0] < 0  # back to the handle's rest pose (turned +x): let it spring back
    assert not cmd.base_velocity.any() and not cmd.walk_gait
    s, cmd = core.step(s, 9.0, X_WH, X_WH, np.zeros(3), (0, 0, 0))  # stays there, standing
    assert s.phase == DOOR_STUCK and np.abs(cmd.twist).max() < 1e-9


def test_handle_turn_is_the_roll_about_the_gripper_x():
    R0 = RollPitchYaw(0.1, -0.3, 0.7).ToRotationMatrix().matrix()
    for phi in (0.0, 0.3, -0.6):
        R = R0 @ RotationMatrix.MakeXRotation(phi).matrix()
        assert unlock.handle_turn(R, R0) == pytest.approx(abs(phi))
    # a turn about the gripper's own z (not the lever's axis) is not a handle turn
    R = R0 @ RotationMatrix.MakeZRotation(0.4).matrix()
    assert unlock.handle_turn(R, R0) == pytest.approx(0.0, abs=1e-12)


def test_bad_unlock_settings_are_refused():
    for name, v in (("unlock_timeout", 0.0), ("unlock_force_down", -1.0), ("unlock_turn_deg", 0)):
        with pytest.raises(ValueError, match=name):
            DoorOpeningCore(DoorOpeningConfig(**{name: v}), X_WH)


# ---- the simulated latch -------------------------------------------------------------------


def test_the_latch_law():
    u = math.radians(25.0)
    assert latch_next(True, True, u - 1e-3, 0.0, u) == 1.0
    assert latch_next(True, True, u, 0.0, u) == 0.0  # the handle turned past: free
    assert latch_next(False, True, 0.0, 0.3, u) == 0.0  # the open door stays free
    assert latch_next(False, True, 0.0, 0.001, u) == 1.0  # closed again: the bolt snaps in
    assert latch_next(True, False, 0.0, 0.0, u) == 0.0  # no latch
    m = DoorModel(latch_stiffness=1000.0, latch_damping=10.0)
    assert latch_torque(m, 0.01, 0.5) == pytest.approx(-15.0)
    assert latch_torque(m, 0.01, -2.0) == 0.0  # never pulls the leaf open
    assert latch_torque(m, -0.01, 1.0) == 0.0  # the stop's side


def door_sim(model: DoorModel, hinge_torque: float, handle_torque: float, t: float = 1.0):
    """The door alone with its latch, constant moments on the leaf (about the hinge, opening) and
    on the lever (turning it down); returns the hinge and handle angles after `t` s, and whether
    the latch holds."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.001)
    (instance,) = Parser(plant).AddModelsFromString(door_sdf(model), "sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("frame", instance))
    plant.Finalize()
    hinge, handle = plant.GetJointByName("hinge"), plant.GetJointByName("handle_hinge")
    latch = builder.AddSystem(DoorLatch(plant, [(model, hinge, handle)]))
    builder.Connect(plant.get_state_output_port(), latch.GetInputPort("state"))
    builder.Connect(
        latch.GetOutputPort("generalized_force"), plant.get_applied_generalized_force_input_port()
    )
    forces = []
    for body, axis, tau in (
        ("leaf", [0, 0, 1.0], hinge_torque),
        ("lever", [-1, 0, 0], handle_torque),
    ):
        F = ExternallyAppliedSpatialForce()
        F.body_index = plant.GetBodyByName(body).index()
        F.p_BoBq_B = np.zeros(3)
        F.F_Bq_W = SpatialForce(tau * np.array(axis, float), np.zeros(3))
        forces.append(F)
    src = builder.AddSystem(ConstantValueSource(AbstractValue.Make(forces)))
    builder.Connect(src.get_output_port(), plant.get_applied_spatial_force_input_port())
    sim = Simulator(builder.Build())
    sim.AdvanceTo(t)
    ctx = plant.GetMyContextFromRoot(sim.get_context())
    flag = latch.GetOutputPort("latched").Eval(latch.GetMyContextFromRoot(sim.get_context()))
    return hinge.get_angle(ctx), handle.get_angle(ctx), bool(flag[0] > 0.5)


def test_the_latched_door_holds_until_the_handle_turns_past_the_unlock_angle():
    m = DoorModel()  # the handle needs k (φ_u − φ_ref) = 1.25 N·m to reach 25°
    theta, phi, latched = door_sim(m, hinge_torque=30.0, handle_torque=0.8)
    assert latched and 0 <= theta < math.radians(0.1)  # 30 N·m: the latch yields 0.09°
    assert 0 < phi < math.radians(m.unlock_angle_deg)
    theta, phi, latched = door_sim(m, hinge_torque=30.0, handle_torque=1.6, t=0.8)
    assert phi > math.radians(m.unlock_angle_deg)  # turned past the unlock angle: free
    assert not latched and theta > math.radians(5)
    theta, _, latched = door_sim(DoorModel(latched=False), hinge_torque=30.0, handle_torque=0.0)
    assert not latched and theta > math.radians(20)  # no latch: today's spring door


@pytest.mark.parametrize("hinge", ["left", "right"])
def test_pushing_the_grasp_point_down_turns_the_handle(hinge):
    d = DoorModel(hinge=hinge)
    plant = MultibodyPlant(0.001)
    Parser(plant).AddModelsFromString(door_sdf(d), "sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("frame"))
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    H, joint = plant.GetFrameByName("handle"), plant.GetJointByName("handle_hinge")
    assert H.body().name() == "lever"  # the grasp weld holds the lever
    p0 = H.CalcPoseInWorld(ctx).translation()
    joint.set_angle(ctx, 0.3)
    X = H.CalcPoseInWorld(ctx)
    dz = X.translation()[2] - p0[2]
    assert dz == pytest.approx(-d.handle_length * math.sin(0.3))  # down
    assert X.translation()[0] == pytest.approx(p0[0])  # in the leaf's plane
    R0 = RotationMatrix().matrix()
    assert unlock.handle_turn(X.rotation().matrix(), R0) == pytest.approx(0.3)
    assert joint.position_lower_limits()[0] == 0.0
    assert joint.position_upper_limits()[0] == pytest.approx(math.radians(d.handle_max_angle_deg))


def test_door_model_latch_problems():
    bad = DoorModel(handle_length=0.2, unlock_angle_deg=50.0, handle_spring_reference=0.1)
    assert [k for k, _ in bad.problems()] == [
        "handle_length",
        "handle_spring_reference",
        "unlock_angle_deg",
    ]
