"""Payload identification and its point-mass model (alma/estimation/payload.py): the terms against
Drake's own plant with the mass welded on, identification from the arm's momentum residual."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import SpatialInertia, UnitInertia

from alma.control.terms import DynamicsTerms
from alma.estimation.limb_observer import LimbForceObserver
from alma.estimation.payload import (
    GRAVITY,
    PayloadIdentifier,
    add_point_mass,
    moment_regressor,
    payload_wrench,
    point_mass_terms,
)
from alma.robot.model import add_robot


def _state(model, seed=0):
    rng = np.random.default_rng(seed)
    q = model.q_nominal.copy()
    q[7:] += rng.uniform(-0.3, 0.3, model.nq - 7)
    quat = RollPitchYaw(rng.uniform(-0.2, 0.2, 3)).ToQuaternion()
    q[0:4] = [quat.w(), quat.x(), quat.y(), quat.z()]
    return q, rng.uniform(-1.0, 1.0, model.nv)


def test_point_mass_terms_equal_drakes_plant_with_the_mass_welded_on(robot):
    """M + m J_pᵀJ_p and h + m J_pᵀ(J̇_p u − g) equal M and h of a plant where a point mass is
    welded at c_G on the gripper frame: the controller's payload model is exact rigid-body dynamics."""
    plant, _, model = robot
    m, c_G = 2.3, np.array([0.07, -0.02, 0.03])
    with_mass = MultibodyPlant(0.0)
    instance, _ = add_robot(with_mass)
    body = with_mass.AddRigidBody(
        "payload",
        instance,
        SpatialInertia(mass=m, p_PScm_E=np.zeros(3), G_SP_E=UnitInertia(0, 0, 0)),
    )
    with_mass.WeldFrames(
        with_mass.GetFrameByName(model.gripper_frame, instance),
        body.body_frame(),
        RigidTransform(c_G),
    )
    with_mass.Finalize()
    ctx = with_mass.CreateDefaultContext()
    q, u = _state(model, 4)
    with_mass.SetPositions(ctx, q)
    with_mass.SetVelocities(ctx, u)
    M_ref = with_mass.CalcMassMatrix(ctx)
    h_ref = with_mass.CalcBiasTerm(ctx) - with_mass.CalcGravityGeneralizedForces(ctx)

    t = DynamicsTerms(plant, model).update(q, u)
    R_WG = t.X_WG.rotation().matrix()
    J_p, Jdu_p = point_mass_terms(t.J_G, t.Jdu_G, t.V_WG, R_WG, c_G)
    M, h, g = add_point_mass(t.M, t.h, t.g, m, J_p, Jdu_p)
    np.testing.assert_allclose(M, M_ref, atol=1e-9)
    np.testing.assert_allclose(h, h_ref, atol=1e-8)
    np.testing.assert_allclose(g, -with_mass.CalcGravityGeneralizedForces(ctx), atol=1e-8)


def test_payload_wrench_is_the_weight_at_the_com():
    R = RotationMatrix(RollPitchYaw(0.3, -0.2, 1.0)).matrix()
    c = np.array([0.1, 0.02, -0.05])
    w = payload_wrench(2.0, c, R)
    f = np.array([0, 0, -2.0 * GRAVITY])
    np.testing.assert_allclose(w[3:], f)
    np.testing.assert_allclose(w[:3], np.cross(R @ c, f))
    np.testing.assert_allclose(moment_regressor(f, R) @ c, w[:3], atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(
    mass=st.floats(0.3, 5.0),
    c=st.lists(st.floats(-0.15, 0.15), min_size=3, max_size=3),
    rpy=st.lists(st.floats(-0.6, 0.6), min_size=3, max_size=3),
)
def test_identification_recovers_mass_and_the_weights_moment(mass, c, rpy):
    """A payload's weight seen at a few gripper orientations: m̂ → m, and the identified (m̂, ĉ)
    predicts the weight's moment at G at the current orientation, short by exactly the prior's
    shrinkage ε/((m g)² + ε) = 1/(4m² + 1) (ε = (0.5 kg · g)²: 20 % at 1 kg, 2.7 % at 3 kg)."""
    c = np.array(c)
    ident = PayloadIdentifier(
        time_constant_s=0.1, max_mass_kg=6.0, max_offset_m=0.3, until_s=math.inf
    )
    base = RotationMatrix(RollPitchYaw(*rpy))
    tilts = [
        RotationMatrix(RollPitchYaw(a, b, 0.0))
        for a, b in ((0, 0), (0.5, 0), (0, 0.5), (-0.5, 0.3))
    ]
    t = 0.0
    for tilt in tilts:
        R = (tilt @ base).matrix()
        for _ in range(400):
            t += 0.0025
            ident.update(t, payload_wrench(mass, c, R), R)
    assert ident.mass == pytest.approx(mass, rel=1e-6)
    n, n_hat = payload_wrench(mass, c, R)[:3], ident.wrench(R)[:3]
    assert (
        np.linalg.norm(n_hat - n) <= (1.0 / (4.0 * mass**2 + 1.0) + 0.01) * np.linalg.norm(n) + 1e-6
    )


def test_identification_is_bounded_gated_and_held():
    R = np.eye(3)
    ident = PayloadIdentifier(0.1, max_mass_kg=4.0, max_offset_m=0.2, until_s=1.0)
    t = 0.0
    for _ in range(200):  # a 10 kg load and a 1 m offset: clipped
        t += 0.0025
        ident.update(t, payload_wrench(10.0, np.array([1.0, 0, 0]), R), R)
    assert ident.mass == pytest.approx(4.0, rel=0.01) and np.linalg.norm(ident.c_G) <= 0.2 + 1e-12
    for _ in range(200):  # wrench mode (a commanded contact): nothing learned
        t += 0.0025
        ident.update(t, payload_wrench(1.0, np.zeros(3), R), R, active=False)
    assert ident.mass == pytest.approx(4.0, rel=0.01)
    for _ in range(400):  # past until_s: held
        t += 0.0025
        ident.update(t, payload_wrench(1.0, np.zeros(3), R), R)
    assert t > 1.0 and ident.mass < 4.0 and ident.identifying is False
    held = ident.mass
    ident.update(t + 1.0, np.full(6, np.nan), R)
    assert ident.mass == held
    ident.update(0.0, np.zeros(6), R)  # time went back: a new run starts over
    assert ident.mass == 0.0 and ident.identifying


def test_identification_rejects_bad_parameters():
    for kwargs in (
        {"time_constant_s": 0.0},
        {"max_mass_kg": math.nan},
        {"max_offset_m": -1.0},
        {"until_s": -1.0},
    ):
        args = {
            "time_constant_s": 0.1,
            "max_mass_kg": 5.0,
            "max_offset_m": 0.3,
            "until_s": 1.0,
        } | kwargs
        with pytest.raises(ValueError, match=next(iter(kwargs))):
            PayloadIdentifier(**args)


def test_arm_observer_sees_the_gripper_wrench_only(robot):
    """The arm's rows of the momentum residual hold the gripper wrench alone, whatever the feet
    carry: with foot forces and a gripper wrench applied, the arm observer returns the wrench."""
    plant, _, model = robot
    q, u = _state(model, 2)
    t = DynamicsTerms(plant, model).update(q, u)
    rng = np.random.default_rng(5)
    w = rng.uniform(-10, 10, 6)
    ext = t.J_G.T @ w + sum(
        t.J_feet_all[3 * i : 3 * i + 3].T @ rng.uniform(0, 150, 3) for i in range(4)
    )
    udot = np.zeros(model.nv)
    tau_u = t.M @ udot + t.h - ext  # the torques that keep u̇ = 0 under those forces
    arm = [model.v_start[j] for j in model.arm_joints]
    obs = LimbForceObserver({"arm": arm}, gain=400.0, damping=0.0)
    for k in range(3):
        obs.update(k * 0.0025, t.M, t.h, u, tau_u)
    np.testing.assert_allclose(obs.force("arm", t.J_G), w, atol=1e-6)
    damped = LimbForceObserver({"arm": arm}, gain=400.0, damping=0.02)
    for k in range(3):
        damped.update(k * 0.0025, t.M, t.h, u, tau_u)
    assert np.linalg.norm(damped.force("arm", t.J_G) - w) < 0.05 * np.linalg.norm(w)
