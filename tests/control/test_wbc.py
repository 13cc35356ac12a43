"""The whole-body controller's core: the solution is dynamically consistent, respects the
limits of priority 1, tracks feasible tasks exactly, and fails safe."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.multibody.tree import MultibodyForces

from alma.control import wbc as wbc_module
from alma.control.references import GRIPPER_WRENCH, hold_references
from alma.control.tasks import Layout, floor_limb_jacobians, floor_singular_values
from alma.control.wbc import (
    STATUS_FALLBACK,
    STATUS_LOWER_LEVEL_FAILED,
    STATUS_OK,
    STATUS_PRIORITY1_RELAXED,
    STATUS_SOLVER_HOLD,
)
from alma.control.wbc_config import TASK_NAMES, Wbc
from alma.control.wbc_stateful import StatefulWholeBodyControl


@pytest.fixture(scope="module")
def wbc(robot):
    plant, _, model = robot
    return StatefulWholeBodyControl(plant, model, Wbc())


def perturbed_state(model, seed):
    rng = np.random.default_rng(seed)
    q = model.q_nominal.copy()
    q[7:] += rng.uniform(-0.1, 0.1, 18)
    u = np.zeros(24)
    u[18:] = rng.normal(scale=0.2, size=6)  # the arm moves; the feet stand still
    return q, u


def test_solution_satisfies_the_full_equations_of_motion(robot, wbc):
    """M u̇* + h = Sᵀτ_d + J_sᵀλ*, checked with the plant's own inverse dynamics."""
    plant, _, model = robot
    q, u = perturbed_state(model, 0)
    refs = hold_references(wbc.terms.update(q, u), model.legs)
    out = wbc.step(q, u, refs)
    assert out.status == STATUS_OK
    ctx = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(ctx, np.concatenate([q, u]))
    forces = MultibodyForces(plant)
    plant.CalcForceElementsContribution(ctx, forces)
    tau_id = plant.CalcInverseDynamics(ctx, out.udot, forces)  # = M u̇ + h
    t = wbc.last_terms
    J_s = np.vstack([t.J_feet[leg] for leg in model.legs])
    lam = out.wrenches[:12]
    rhs = np.concatenate([np.zeros(6), out.tau]) + J_s.T @ lam
    assert np.allclose(tau_id, rhs, atol=1e-6)


def test_priority_one_limits_hold(robot, wbc):
    _, _, model = robot
    q, u = perturbed_state(model, 1)
    out = wbc.step(q, u, hold_references(wbc.terms.update(q, u), model.legs))
    assert np.all(np.abs(out.tau) <= model.effort_limit + 1e-6)
    cfg = wbc.config
    mu = cfg.friction_coefficient / np.sqrt(2)
    for i in range(4):
        f = out.wrenches[3 * i : 3 * i + 3]
        assert f[2] >= cfg.min_normal_force - 1e-6
        assert abs(f[0]) <= mu * f[2] + 1e-6 and abs(f[1]) <= mu * f[2] + 1e-6
    # The robot's weight is carried by the feet.
    assert out.wrenches[2:12:3].sum() == pytest.approx(model.total_mass * 9.81, rel=0.05)


def test_feasible_motion_tasks_are_tracked_exactly(robot, wbc):
    """A small gripper offset and a COM shift: the solved accelerations realise the PD references."""
    _, _, model = robot
    q, u = model.q_nominal.copy(), np.zeros(24)
    t = wbc.terms.update(q, u)
    refs = hold_references(t, model.legs)
    refs.gripper_p.p = refs.gripper_p.p + np.array([0.01, -0.01, 0.02])
    refs.com.p = refs.com.p + np.array([0.01, 0.005, 0.0])
    out = wbc.step(q, u, refs)
    names = list(wbc_module.TASK_NAMES)
    for task in (
        "com_xy",
        "torso_height",
        "torso_orientation",
        "gripper_motion",
        "no_contact_motion",
        "eom",
    ):
        assert out.task_errors[names.index(task)] < 1e-3, task
    t = wbc.last_terms
    a_G = t.J_G @ out.udot + t.Jdu_G
    kp = np.array(wbc.config.gains["gripper_motion"].kp)
    assert np.allclose(a_G[3:], kp[3:] * np.array([0.01, -0.01, 0.02]), atol=1e-2)


def test_gripper_wrench_is_the_commanded_one(robot, wbc):
    _, _, model = robot
    q, u = model.q_nominal.copy(), np.zeros(24)
    refs = hold_references(wbc.terms.update(q, u), model.legs)
    refs.contact[-1] = True
    refs.gripper_mode = GRIPPER_WRENCH
    refs.gripper_wrench = np.array([0.5, 0, 1.0, 10.0, -5.0, 20.0])
    out = wbc.step(q, u, refs)
    assert out.status == STATUS_OK
    assert np.allclose(out.wrenches[-6:], refs.gripper_wrench, atol=1e-6)


def test_non_finite_input_falls_back_safely(robot, wbc):
    _, _, model = robot
    q, u = model.q_nominal.copy(), np.zeros(24)
    refs = hold_references(wbc.terms.update(q, u), model.legs)
    bad_u = u.copy()
    bad_u[3] = np.nan
    out = wbc.step(q, bad_u, refs)
    assert out.status == STATUS_FALLBACK and "non-finite" in out.message
    assert np.all(np.isfinite(out.tau))
    refs.com.p = np.array([np.inf, 0, 0])
    out = wbc.step(q, u, refs)
    assert out.status == STATUS_FALLBACK and "com_xy" in out.message
    assert np.all(np.isfinite(out.tau)) and np.any(out.tau != 0)  # gravity compensation


def test_injected_solver_failures_are_reported(robot, monkeypatch):
    plant, _, model = robot
    core = StatefulWholeBodyControl(plant, model, Wbc())
    q, u = model.q_nominal.copy(), np.zeros(24)
    refs = hold_references(core.terms.update(q, u), model.legs)
    ok = core.step(q, u, refs)
    from alma.control import hqp

    real_solve = hqp.HierarchicalQP.solve

    def fail_level(k):
        def solve(self, levels):
            result = real_solve(self, levels[:k])
            msg = f"level {k} (tasks: {[t.name for t in levels[k]]}) failed: injected"
            return dataclasses.replace(result, ok=False, failed_level=k, message=msg)

        return solve

    monkeypatch.setattr(hqp.HierarchicalQP, "solve", fail_level(1))
    out = core.step(q, u, refs)
    assert out.status == STATUS_LOWER_LEVEL_FAILED and "com_xy" in out.message
    assert np.all(np.isfinite(out.tau)) and np.all(np.abs(out.tau) <= model.effort_limit + 1e-6)
    monkeypatch.setattr(hqp.HierarchicalQP, "solve", fail_level(0))
    # rung c: the last command is held for `solver_error_ticks` ticks, then the fallback
    held = [core.step(q, u, refs) for _ in range(core.config.solver_error_ticks)]
    last = core.memory_view()["tau_last"].copy()
    for h in held:
        assert h.status == STATUS_SOLVER_HOLD and h.message.startswith("last command held")
        np.testing.assert_array_equal(h.tau, last)
    assert core.memory_view()["solver_hold_ticks"][0] == len(held)
    out = core.step(q, u, refs)
    assert out.status == STATUS_FALLBACK and "eom" in out.message
    # The fallback holds the robot against gravity like the solved controller, roughly.
    assert np.allclose(out.tau[:12], ok.tau[:12], atol=8.0)
    monkeypatch.setattr(hqp.HierarchicalQP, "solve", real_solve)
    assert core.step(q, u, refs).status == STATUS_OK  # solved again: the count starts over
    assert core.memory_view()["solver_errors"][0] == 0


def test_hierarchy_is_data(robot):
    plant, _, model = robot
    with pytest.raises(ValueError, match="unknown task"):
        StatefulWholeBodyControl(plant, model, Wbc(levels=[["eom", "no_such_task"]]))
    # Moving the torso orientation below the gripper still solves, with its own error.
    levels = [
        ["eom", "torque_limits", "friction_cone", "no_contact_motion"],
        ["com_xy", "torso_height", "gripper_motion"],
        ["torso_orientation"],
        ["contact_wrench_min"],
    ]
    core = StatefulWholeBodyControl(plant, model, Wbc(levels=levels))
    q, u = model.q_nominal.copy(), np.zeros(24)
    refs = hold_references(core.terms.update(q, u), model.legs)
    assert core.step(q, u, refs).status == STATUS_OK


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.01, 0.5))
def test_singular_value_floor(seed, sigma_min):
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(6, 24))
    cols = np.arange(18, 24)
    # Make the limb block rank-deficient half of the time.
    if seed % 2:
        J[:, 23] = J[:, 22] * rng.normal()
    Jf = floor_singular_values(J, cols, sigma_min)
    s = np.linalg.svd(Jf[:, cols], compute_uv=False)
    s0 = np.linalg.svd(J[:, cols], compute_uv=False)
    assert s.min() >= sigma_min * (1 - 1e-9)
    assert np.allclose(np.sort(s), np.sort(np.maximum(s0, sigma_min)), atol=1e-9)
    assert np.array_equal(Jf[:, :18], J[:, :18])
    if s0.min() >= sigma_min:
        assert np.allclose(Jf, J)


def test_layout():
    L = Layout(24, ("LF", "RH"), True)
    assert L.n == 24 + 6 + 6 and L.foot("RH") == slice(27, 30) and L.gripper == slice(30, 36)


@pytest.mark.parametrize("knee, singular", [(0.0, True), (-0.02, True), (-1.0, False)])
def test_limb_floor_fast_check_agrees_with_the_svd(robot, knee, singular):
    """The Cholesky shortcut of `_limbs` floors exactly what the SVD-based floor does: a
    straight knee (singular leg) is floored, a bent one is passed through untouched."""
    plant, _, model = robot
    core = StatefulWholeBodyControl(plant, model, Wbc())
    q = model.q_nominal.copy()
    knee_joint = model.leg_joints["LF"][-1]
    q[model.q_start[knee_joint]] = knee
    t = core.terms.update(q, np.zeros(24))
    limbs = core._limbs(t)
    cols = [core._limb_cols[leg] for leg in model.legs] + [core._limb_cols["arm"]]
    ref = floor_limb_jacobians(list(t.J_feet.values()) + [t.J_G], cols, core.config.sigma_min)
    s = np.linalg.svd(t.J_feet["LF"][:, core._limb_cols["LF"]], compute_uv=False)
    assert (s.min() < core.config.sigma_min) == singular  # (the premise: straight knee = singular)
    assert (limbs[0].P is not None) == singular
    assert all(limb.P is None for limb in limbs[1:])
    for got, want in zip(limbs, ref):
        assert np.allclose(got.J, want.J, atol=1e-12)
        assert (got.P is None) == (want.P is None)


def test_wrong_model_masses_change_the_model_only(robot):
    """`model_mass_error` scales the controller's model (its total mass moves, within ±e) and
    it still stands the robot: the solution carries the model's weight."""
    plant, _, model = robot
    core = StatefulWholeBodyControl(plant, model, Wbc(model_mass_error=0.1, model_mass_seed=3))
    assert core.terms.mass != pytest.approx(model.total_mass, rel=1e-6)
    assert abs(core.terms.mass / model.total_mass - 1.0) < 0.1
    q, u = model.q_nominal.copy(), np.zeros(24)
    out = core.step(q, u, hold_references(core.terms.update(q, u), model.legs))
    assert out.status == STATUS_OK
    assert out.wrenches[2:12:3].sum() == pytest.approx(core.terms.mass * 9.81, rel=0.05)
    with pytest.raises(ValueError, match="model_mass_error"):
        StatefulWholeBodyControl(plant, model, Wbc(model_mass_error=1.5))


def test_an_infeasible_top_level_takes_its_minimum_violation_solution_and_says_why(robot):
    """A minimum normal force the robot's weight cannot provide (4 × 3000 N): priority 1 has no
    exact solution; its minimum-violation solution goes out (rung a), τ clamped, the worst row
    named, no fallback."""
    plant, _, model = robot
    core = StatefulWholeBodyControl(plant, model, Wbc(min_normal_force=3000.0))
    q, u = model.q_nominal.copy(), np.zeros(24)
    out = core.step(q, u, hold_references(core.terms.update(q, u), model.legs))
    assert out.status == STATUS_PRIORITY1_RELAXED and "priority 1 relaxed" in out.message
    assert np.all(np.isfinite(out.tau)) and np.all(np.abs(out.tau) <= model.effort_limit)
    m = core.memory_view()
    assert m["relaxed_ticks"][0] == 1
    assert f"at {TASK_NAMES[int(m['relaxed_task'][0])]}[{int(m['relaxed_row'][0])}]" in out.message


def test_a_fast_joint_alone_never_engages_the_fallback(robot):
    """A joint beyond `abort_joint_speed`, for one tick or for many, is counted (its ticks,
    once back under), not acted on: only a tilt beyond `abort_tilt` is a fall (rung c)."""
    plant, _, model = robot
    core = StatefulWholeBodyControl(plant, model, Wbc())
    q, u = model.q_nominal.copy(), np.zeros(24)
    refs = hold_references(core.terms.update(q, u), model.legs)
    fast = u.copy()
    fast[8] = 30.0  # a knee
    assert core.step(q, fast, refs).status != STATUS_FALLBACK
    assert core.step(q, u, refs).status != STATUS_FALLBACK and core.abort_speed_spikes == 1
    assert all(core.step(q, fast, refs).status != STATUS_FALLBACK for _ in range(10))
    core.step(q, u, refs)
    assert core.abort_speed_spikes == 11
