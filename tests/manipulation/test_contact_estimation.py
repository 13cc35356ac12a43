"""Contact forces from measured joint torques: the observer and least-squares cores on exact
synthetic dynamics, the LeafSystem with FixValue, and closed-loop sims against Drake's truth."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from alma.manipulation.contact_estimation import (
    ContactForceEstimator,
    ContactJacobians,
    generalized_actuation,
    observer_gain_fraction,
    observer_step,
    solve_contact_forces,
)
from alma.manipulation.estimation_check import APPLIED_WRENCH, run_check

RNG = np.random.default_rng(5)
LAMBDA = np.concatenate(
    [
        [3.0, -2.0, 95.0],
        [-4.0, 1.0, 88.0],
        [2.0, 3.0, 80.0],
        [1.0, -1.0, 84.0],
        [1.5, -0.5, 2.0, -30.0, 12.0, 8.0],
    ]
)


@pytest.fixture(scope="module")
def jac(robot):
    plant, _, model = robot
    return ContactJacobians(plant, model)


def test_generalized_actuation_selects_the_joint_velocities(robot):
    _, _, model = robot
    S_T = generalized_actuation(model)
    tau = np.arange(1.0, model.n_joints + 1)
    gen = S_T @ tau
    np.testing.assert_array_equal(gen[:6], np.zeros(6))
    for j in model.joint_names:
        assert gen[model.v_start[j]] == tau[model.actuator_index[j]]


def test_least_squares_recovers_the_forces_and_reports_what_it_cannot_explain(robot, jac):
    _, _, model = robot
    _, _, J = jac.update(model.q_nominal, np.zeros(model.nv))
    r = np.vstack(J).T @ LAMBDA
    est = solve_contact_forces(r, J, [True] * 5)
    np.testing.assert_allclose(est.forces, LAMBDA, atol=1e-9)
    assert est.rank == est.unknowns == 18 and np.linalg.norm(est.residual) < 1e-9
    # the gripper left out of the contact set: its wrench stays unexplained in the residual
    est = solve_contact_forces(r, J, [True, True, True, True, False])
    np.testing.assert_array_equal(est.forces[12:], np.zeros(6))
    assert np.linalg.norm(est.residual) > 5.0
    with pytest.raises(ValueError, match="5 contact Jacobians but 4"):
        solve_contact_forces(r, J, [True] * 4)


def test_observer_recovers_the_forces_of_exact_discrete_dynamics(robot, jac):
    """u_k = u_{k−1} + Δt M⁻¹(Sᵀτ + J_cᵀλ − h) at (q_{k−1}, u_{k−1}) — a semi-implicit step, like
    the simulator's: with α = 1 the observer gives λ back exactly; with α < 1 it converges as
    (1 − α)^k."""
    plant, _, model = robot
    dt = 0.001
    q = model.q_nominal.copy()
    u_prev = 0.3 * RNG.standard_normal(model.nv)
    tau = 10.0 * RNG.standard_normal(model.n_joints)
    M, h, J = jac.update(q, u_prev)
    S_T = generalized_actuation(model)
    u = u_prev + dt * np.linalg.solve(M, S_T @ tau + np.vstack(J).T @ LAMBDA - h)
    r = observer_step(np.zeros(model.nv), M, h, u_prev, u, S_T @ tau, 1.0, dt)
    _, _, J_now = jac.update(q, u)  # same q: the Jacobians of this tick
    np.testing.assert_allclose(solve_contact_forces(r, J_now, [True] * 5).forces, LAMBDA, atol=1e-7)
    alpha, r = 0.1, np.zeros(model.nv)
    for _ in range(30):
        r = observer_step(r, M, h, u_prev, u, S_T @ tau, alpha, dt)
    lam = solve_contact_forces(r, J_now, [True] * 5).forces
    np.testing.assert_allclose(lam, (1 - (1 - alpha) ** 30) * LAMBDA, atol=1e-6)


def test_gain_must_give_a_stable_discrete_filter():
    assert observer_gain_fraction(50.0, 0.0025) == pytest.approx(0.125)
    with pytest.raises(ValueError, match="K_O Δt"):
        observer_gain_fraction(500.0, 0.0025)
    with pytest.raises(ValueError, match="K_O Δt"):
        ContactForceEstimator(rate_hz=400.0, gain=0.0)
    with pytest.raises(ValueError, match="5 flags"):
        ContactForceEstimator(contacts=(True,) * 4)


def test_leaf_system_ports_and_nan_inputs(robot):
    _, _, model = robot
    est = ContactForceEstimator(rate_hz=400.0, gain=50.0, always_gripper=False)
    assert est.GetInputPort("estimated_state").size() == model.nq + model.nv
    assert est.GetInputPort("measured_joint_torques").size() == model.n_joints
    assert est.GetInputPort("contact_state").size() == 5
    assert est.GetOutputPort("contact_forces").size() == 18
    assert est.GetOutputPort("generalized_contact_force").size() == model.nv
    sim = Simulator(est)
    context = sim.get_mutable_context()
    x = np.concatenate([model.q_nominal, np.zeros(model.nv)])
    est.GetInputPort("estimated_state").FixValue(context, x)
    # u̇ = 0: the observer tends to r = h − Sᵀτ_m, whatever τ_m (here the joint rows of h − J_cᵀλ)
    M, h, J = ContactJacobians(*robot[::2]).update(model.q_nominal, np.zeros(model.nv))
    S_T = generalized_actuation(model)
    tau = np.linalg.pinv(S_T) @ (h - np.vstack(J).T @ LAMBDA)
    est.GetInputPort("measured_joint_torques").FixValue(context, tau)
    sim.Initialize()
    sim.AdvanceTo(0.5)  # 200 ticks at α = 0.125: (1 − α)^199 ≈ 3e-12
    expected = solve_contact_forces(h - S_T @ tau, J, [True] * 5)
    lam = est.GetOutputPort("contact_forces").Eval(context)
    status = est.GetOutputPort("status").Eval(context)
    assert status[0] == 1 and status[2] == 0
    np.testing.assert_allclose(lam, expected.forces, atol=1e-6)
    assert status[1] == pytest.approx(np.linalg.norm(expected.residual), rel=1e-6)
    # the gripper out of the contact set through the port
    est.GetInputPort("contact_state").FixValue(context, [1, 1, 1, 1, 0])
    sim.AdvanceTo(0.51)
    np.testing.assert_array_equal(
        est.GetOutputPort("contact_forces").Eval(context)[12:], np.zeros(6)
    )
    lam = est.GetOutputPort("contact_forces").Eval(context)
    held = lam.copy()
    est.GetInputPort("measured_joint_torques").FixValue(context, np.full(model.n_joints, np.nan))
    sim.AdvanceTo(0.61)
    np.testing.assert_array_equal(est.GetOutputPort("contact_forces").Eval(context), held)
    assert est.GetOutputPort("status").Eval(context)[2] == 40


# ---- closed loop against the simulator's truth ------------------------------------------


def test_applied_gripper_wrench_and_feet_at_the_plant_rate():
    """Joint PD stand, 28 N + 2.7 N·m applied at G from 0.15 s; estimator at 1 kHz (the plant's
    step), K_O = 50/s. Errors against the truth through the observer's own lag."""
    result = run_check("applied", duration=1.0, rate_hz=1000.0, gain=50.0)
    e = result.errors()
    assert e["truth_gripper_force_max_N"] == pytest.approx(np.linalg.norm(APPLIED_WRENCH[3:]))
    assert e["lag_gripper_force_max_N"] < 1.0  # measured 0.42 N of 27.7 N
    assert e["lag_gripper_moment_max_Nm"] < 0.4  # 0.17 N·m of 2.7 N·m
    assert e["lag_foot_force_max_N"] < 1.0  # 0.32 N of ~92 N per foot
    assert e["lag_foot_force_rms_N"] < 0.2  # 0.08 N


def test_applied_gripper_wrench_at_the_control_rate():
    """The same at 400 Hz, the WBC's rate: the 1 ms plant is then sampled every 2 or 3 steps."""
    e = run_check("applied", duration=1.0, rate_hz=400.0, gain=50.0).errors()
    assert e["lag_gripper_force_max_N"] < 1.0  # 0.46 N
    assert e["lag_foot_force_max_N"] < 2.0  # 0.9 N


def test_wbc_on_a_welded_handle_matches_the_weld_reaction_and_the_feet():
    """The `gripper_wrench` scenario (WBC commanding −30 N then +25 N lateral at the handle):
    the estimate against the weld's reaction and the feet's contact forces."""
    e = run_check("handle", duration=3.0, rate_hz=1000.0, gain=50.0).errors()
    assert e["truth_gripper_force_max_N"] > 25.0
    assert e["lag_gripper_force_max_N"] < 0.3  # measured 0.08 N
    assert e["lag_foot_force_max_N"] < 0.3  # 0.07 N
    assert e["steady_gripper_force_max_N"] < 0.3  # 0.09 N, > 0.15 s after each step
    assert e["steady_foot_force_max_N"] < 0.5  # 0.16 N
