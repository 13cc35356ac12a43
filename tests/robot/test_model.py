"""The converted robot: loads offline, keeps the upstream kinematics and inertias exactly."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from alma.robot.upstream import locate

UPSTREAM_MASS = 35.69  # kg, the upstream anymal-kinova.urdf (paper: ANYmal B + 4.4 kg Jaco2)


def upstream_bare_plant():
    """The upstream URDF with only its geometry and transmissions stripped and the one
    invalid inertia fixed: an independent reference for kinematics and inertias."""
    root = ET.parse(locate().urdf).getroot()
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for e in link.findall(tag):
                link.remove(e)
        if link.get("name") == "base":
            inertia = link.find("inertial/inertia")
            for k in ("ixy", "ixz", "iyz"):
                inertia.set(k, "0")
    for t in root.findall("transmission"):
        root.remove(t)
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModelsFromString(ET.tostring(root, encoding="unicode"), "urdf")
    plant.Finalize()
    return plant


def upstream_mass() -> float:
    root = ET.parse(locate().urdf).getroot()
    return sum(float(m.get("value")) for m in root.iter("mass"))


def test_model_sizes_and_actuators(robot):
    plant, instance, model = robot
    assert (plant.num_positions(), plant.num_velocities()) == (25, 24)
    assert plant.num_actuators() == 18 == model.n_joints
    assert model.legs == ("LF", "RF", "LH", "RH")
    assert all(len(js) == 3 for js in model.leg_joints.values()) and len(model.arm_joints) == 6
    # Effort limits are the upstream ones, joint by joint.
    upstream = {
        j.get("name"): float(j.find("limit").get("effort"))
        for j in ET.parse(locate().urdf).getroot().findall("joint")
        if j.get("type") == "revolute"
    }
    for name, limit in zip(model.joint_names, model.effort_limit):
        assert limit == upstream[name] > 0
    # Actuation order = q_j order = v_j order.
    assert [model.actuator_index[j] for j in model.joint_names] == list(range(18))
    assert list(model.joint_v_indices) == list(range(6, 24))
    assert list(model.joint_q_indices) == list(range(7, 25))


def test_total_mass_matches_upstream(robot):
    _, _, model = robot
    assert upstream_mass() == pytest.approx(UPSTREAM_MASS, abs=0.01)
    assert model.total_mass == pytest.approx(upstream_mass(), rel=0.005)


def test_frames_and_dynamics_match_upstream(robot):
    plant, instance, model = robot
    ref = upstream_bare_plant()
    ctx, ref_ctx = plant.CreateDefaultContext(), ref.CreateDefaultContext()
    rng = np.random.default_rng(0)
    frames = list(model.foot_frames.values()) + [model.gripper_frame, model.shoulder_frame]
    for _ in range(5):
        q = model.q_nominal.copy()
        q[7:] += rng.uniform(-0.5, 0.5, 18)
        quat = rng.normal(size=4)
        q[:4] = quat / np.linalg.norm(quat)
        plant.SetPositions(ctx, q)
        ref.SetPositions(ref_ctx, q)  # same joint order: the conversion keeps the tree
        for f in frames:
            X = plant.GetFrameByName(f).CalcPoseInWorld(ctx)
            X_ref = ref.GetFrameByName(f).CalcPoseInWorld(ref_ctx)
            assert np.allclose(X.GetAsMatrix4(), X_ref.GetAsMatrix4(), atol=1e-12), f
        # Only the welded-closed fingers (4 x 10 g) move mass: M agrees to well under 1 %.
        M, M_ref = plant.CalcMassMatrix(ctx), ref.CalcMassMatrix(ref_ctx)
        assert np.abs(M - M_ref).max() <= 2e-3 * np.abs(M_ref).max()


def test_foot_and_gripper_frames(robot):
    plant, _, model = robot
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, model.q_nominal)
    feet = {
        leg: plant.GetFrameByName(f).CalcPoseInWorld(ctx).translation()
        for leg, f in model.foot_frames.items()
    }
    # Mirror symmetry of the standing pose: left/right and front/hind.
    assert np.allclose(feet["LF"] * [1, -1, 1], feet["RF"], atol=1e-9)
    assert np.allclose(feet["LF"] * [-1, 1, 1], feet["LH"], atol=1e-9)
    assert feet["LF"][0] > 0.3 and feet["LF"][1] > 0.15
    gripper = plant.GetFrameByName(model.gripper_frame).CalcPoseInWorld(ctx).translation()
    assert gripper[2] > model.nominal_base_height + 0.2  # "arm up"
    assert model.foot_radius == 0.031
    assert model.nominal_joint_positions.shape == (18,)


def test_limits_are_consistent(robot):
    _, _, model = robot
    assert np.all(model.q_lower < model.q_upper)
    assert np.all(model.v_limit > 0) and np.all(model.effort_limit > 0)
    q0 = model.nominal_joint_positions
    assert np.all((q0 >= model.q_lower) & (q0 <= model.q_upper))
