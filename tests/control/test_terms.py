"""The per-tick dynamics terms against finite differences and the plant's own algorithms."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.tree import JacobianWrtVariable

from alma.control.terms import DynamicsTerms


def random_state(model, rng):
    q = model.q_nominal.copy()
    quat = np.array([1.0, 0, 0, 0]) + 0.2 * rng.normal(size=4)
    q[:4] = quat / np.linalg.norm(quat)
    q[4:7] += rng.normal(scale=0.1, size=3)
    q[7:] += rng.uniform(-0.4, 0.4, 18)
    u = rng.normal(scale=1.0, size=24)
    return q, u


def integrate(plant, ctx, q, u, dt):
    """q(t + dt) for constant u, through the plant's own q̇ = N(q) u map (quaternion kept unit)."""
    plant.SetPositions(ctx, q)
    qdot = plant.MapVelocityToQDot(ctx, u)
    q2 = q + dt * qdot
    q2[:4] /= np.linalg.norm(q2[:4])
    return q2


def setup(robot, seed):
    """(plant, model, terms, q, u, terms at (q, u), a fresh plant context)."""
    plant, _, model = robot
    terms = DynamicsTerms(plant, model)
    q, u = random_state(model, np.random.default_rng(seed))
    return plant, model, terms, q, u, terms.update(q, u), plant.CreateDefaultContext()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_com_terms_match_finite_differences(robot, seed):
    plant, model, terms, q, u, t0, ctx = setup(robot, seed)
    plant.SetPositionsAndVelocities(ctx, np.concatenate([q, u]))
    # J_com = M[3:6]/m equals the plant's own COM Jacobian.
    J_ref = plant.CalcJacobianCenterOfMassTranslationalVelocity(
        ctx, JacobianWrtVariable.kV, plant.world_frame(), plant.world_frame()
    )
    assert np.allclose(t0.J_com, J_ref, atol=1e-12)
    # J̇_com u from (C u)[3:6]/m equals the plant's (slow) bias COM acceleration ...
    a_ref = plant.CalcBiasCenterOfMassTranslationalAcceleration(
        ctx, JacobianWrtVariable.kV, plant.world_frame(), plant.world_frame()
    )
    assert np.allclose(t0.Jdu_com, a_ref, atol=1e-10)
    # ... and central finite differences of v_com(q(t)) = J_com(q(t)) u along constant u.
    dt = 1e-6
    vp = terms.update(integrate(plant, ctx, q, u, dt), u).v_com
    vm = terms.update(integrate(plant, ctx, q, u, -dt), u).v_com
    assert np.allclose((vp - vm) / (2 * dt), t0.Jdu_com, atol=1e-5)


@pytest.mark.parametrize("seed", [3, 4])
def test_jacobians_and_bias_match_finite_differences(robot, seed):
    plant, model, terms, q, u, t0, ctx = setup(robot, seed)
    dt = 1e-6
    qp, qm = integrate(plant, ctx, q, u, dt), integrate(plant, ctx, q, u, -dt)
    tp, tm = terms.update(qp, u), terms.update(qm, u)
    for leg in model.legs:
        # J u is the time derivative of the contact point position ...
        assert np.allclose(
            (tp.p_feet[leg] - tm.p_feet[leg]) / (2 * dt), t0.J_feet[leg] @ u, atol=1e-6
        )
        # ... and J̇u the derivative of J u along the motion.
        assert np.allclose(
            (tp.v_feet[leg] - tm.v_feet[leg]) / (2 * dt), t0.Jdu_feet[leg], atol=1e-5
        )
    assert np.allclose(
        (tp.X_WG.translation() - tm.X_WG.translation()) / (2 * dt), t0.V_WG[3:], atol=1e-6
    )
    assert np.allclose((tp.V_WG - tm.V_WG) / (2 * dt), t0.Jdu_G, atol=1e-5)
    assert np.allclose((tp.p_com - tm.p_com) / (2 * dt), t0.v_com, atol=1e-6)


def test_equations_of_motion_match_inverse_dynamics(robot):
    plant, _, model = robot
    terms = DynamicsTerms(plant, model)
    rng = np.random.default_rng(7)
    q, u = random_state(model, rng)
    t = terms.update(q, u)
    udot = rng.normal(size=24)
    ctx = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(ctx, np.concatenate([q, u]))
    from pydrake.multibody.tree import MultibodyForces

    forces = MultibodyForces(plant)
    plant.CalcForceElementsContribution(ctx, forces)  # gravity
    tau_id = plant.CalcInverseDynamics(ctx, udot, forces)
    assert np.allclose(t.M @ udot + t.h, tau_id, atol=1e-9)
