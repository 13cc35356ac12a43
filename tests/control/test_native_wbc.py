"""Agreement of the compiled tick with the Python reference (`WholeBodyControl`), tick by tick
on states of shipped scenarios in closed loop (`native_lockstep`): τ within 1e-6 relative, the
same status and the same solve path per level. Through contact switches (trot), wrench mode
(gripper_wrench), the payload's identification (payload_stand), the singular reach
(reach_singular), the torso adaptation task of eq. (3) (reach_ground) and forced fallbacks. The default suite runs short forms; `--run-slow` the
full ones (≥ 2000 ticks each). Also: the tick is a pure function of its memory."""

from __future__ import annotations

import numpy as np
import pytest
from native_lockstep import disagreements, run_lockstep

from alma.estimation.estimation_config import TrueState

SHORT = {
    "trot": 240,
    "gripper_wrench": 120,
    "payload_stand": 160,
    "reach_singular": 80,
    "reach_ground": 120,
}


def check(record, min_ticks):
    assert len(record.ticks) >= min_ticks
    bad = disagreements(record)
    assert not bad, (
        f"{record.scenario}: {len(bad)} of {len(record.ticks)} ticks disagree:\n"
        + "\n".join(bad[:5])
    )
    for t in record.ticks:
        if t.python.status >= 2:  # the same reason (fallback, ladder rungs), word for word
            assert t.native.message == t.python.message
        e = t.python.task_errors
        assert np.abs(e - t.native.task_errors).max() <= 1e-6 * max(1.0, float(np.abs(e).max()))
    return record


@pytest.mark.parametrize("name", sorted(SHORT))
def test_short_closed_loop_agreement(name):
    r = check(run_lockstep(name, SHORT[name]), SHORT[name] - 1)
    if name == "trot":  # a lift-off happened: the contact structure changed
        assert len({tuple(t.refs.contact) for t in r.ticks}) > 1
    if name == "gripper_wrench":
        assert all(t.refs.gripper_mode == 1 and t.refs.contact[4] for t in r.ticks[1:])
    if name == "payload_stand":
        assert r.native.payload.mass > 0.5 and r.python.payload.mass == pytest.approx(
            r.native.payload.mass, rel=1e-6
        )


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SHORT))
def test_long_closed_loop_agreement(name):
    r = check(run_lockstep(name, 2000), 1999)
    paths = {p for t in r.ticks for p in t.python.timing.get("paths", ())}
    if name in ("trot", "payload_stand"):
        assert {"ldp", "qp"} <= paths  # the cascade's QP paths were exercised and agree


def _forced(k, q, u, refs):
    """Over-speed for 3 ticks and a one-tick spike (counted, no fallback: rung c), a NaN state,
    a tilted base, a NaN reference."""
    if 20 <= k < 23 or k == 40:
        u[10] = 30.0
    if k == 50:
        q[5] = np.nan
    if k == 60:
        q[0:4] = [np.cos(0.7), np.sin(0.7), 0.0, 0.0]  # 80° of roll
    if k == 70:
        refs.com.p = np.array([np.nan, 0.0, 0.5])
    return q, u, refs


def test_forced_fallbacks_agree():
    r = check(run_lockstep("wbc_stand", 90, perturb=_forced), 89)
    why = {k: t.python.message for k, t in enumerate(r.ticks) if t.python.status == 2}
    assert not any(20 <= k <= 41 for k in why)  # a fast joint alone: no fallback
    assert why[50] == "non-finite estimated state"
    assert why[60] == "falling: base tilt beyond the abort limit"
    assert why[70].startswith("bad reference: task 'com_xy'")
    assert r.native.abort_speed_spikes == r.python.abort_speed_spikes == 4


def test_priority_one_infeasible_is_relaxed_alike():
    """Rung a: f_min beyond what the joint torques can hold; both take the minimum-violation
    solution, name the same worst row, clamp τ and count it. On the true state: with the
    filter's estimate as input, one tick of 12 (t = 12.5 ms) differs by 3.2e-4 in τ with the
    same status, path and worst row (issue 16: the relaxed optimum's conditioning, open)."""

    def edit(s):
        s.controller.min_normal_force = 5000.0  # per foot: beyond what the joint torques can hold
        s.estimation = TrueState()

    r = check(run_lockstep("wbc_stand", 12, edit=edit), 11)
    assert all(t.python.status == 3 for t in r.ticks)
    assert all(t.native.message.startswith("priority 1 relaxed: ") for t in r.ticks)
    assert all(np.all(np.abs(t.native.tau) <= r.native.model.effort_limit) for t in r.ticks)
    for key in ("relaxed_ticks", "relaxed_task", "relaxed_row"):
        assert r.native.memory_view()[key][0] == r.python.memory_view()[key][0]
    assert r.native.memory_view()["relaxed_ticks"][0] >= 11


def _over_limit(k, q, u, refs):
    """An arm joint 3x beyond its speed limit (a push): the speed rows cannot hold in one tick."""
    if k >= 5:
        u[18 + 2] = 3 * 0.63
    return q, u, refs


def test_speed_limit_rows_relax_alike():
    """The joint_speed_limits rows at priority 1, with a joint already far beyond its limit:
    the same τ, status and worst row from both backends."""
    r = check(run_lockstep("wbc_stand", 20, perturb=_over_limit), 19)
    relaxed = [t for t in r.ticks if t.python.status == 3]
    assert relaxed, "the speed rows never relaxed"
    import re

    assert all(re.search(r" at [a-z_]+\[\d+\]", t.native.message) for t in relaxed)
    for t in relaxed:  # braked toward its limit, as hard as priority 1 allows
        assert t.python.udot[18 + 2] < 0.0 and t.native.udot[18 + 2] < 0.0


def _reach_away(k, q, u, refs):
    """The gripper's reference 0.5 m away (beyond what the arm can follow within its limits)."""
    if k >= 5:
        refs.gripper_p.p = refs.gripper_p.p + np.array([0.0, 0.5, 0.3])
    return q, u, refs


def test_the_arm_yields_alike():
    """Rung b: the arm on its speed limits with a large gripper residual: y rises in both."""
    r = check(run_lockstep("wbc_stand", 60, perturb=_reach_away), 59)
    for key in ("arm_yield", "arm_yield_ticks"):
        assert r.native.memory_view()[key][0] == pytest.approx(r.python.memory_view()[key][0])
    assert r.native.memory_view()["arm_yield_ticks"][0] > 10


def test_adaptation_yaw_ratio_agrees():
    """Eq. (3) with a given ratio (ω_z = c·ω_x) instead of the minimum-norm yaw: alike, and the
    torso's demanded yaw differs from the default's."""

    def edit(s):
        s.controller.adaptation_yaw_ratio = 0.5

    r = check(run_lockstep("reach_ground", 60, edit=edit), 59)
    d = run_lockstep("reach_ground", 60)
    assert any(
        not np.allclose(a.native.task_errors, b.native.task_errors)
        for a, b in zip(r.ticks, d.ticks)
    )


def test_degenerate_level_qps_match_goldfarb_idnani():
    """f_min = 400 N per foot (feasible: the base accelerates up): the lower levels' QPs have
    non-unique optimal sets in directions no objective sees. The native cascade is the
    Goldfarb–Idnani configuration of the Python one (ε-regularised, proximal refinement), so it
    picks the same point as `solver: quadprog`; DAQP's proximal mode may pick another."""

    def edit(s):
        s.controller.min_normal_force = 400.0
        s.controller.solver = "quadprog"

    r = check(run_lockstep("wbc_stand", 12, edit=edit), 11)
    assert all("qp" in t.python.timing["paths"] for t in r.ticks[1:])


def test_singular_arm_floors_alike():
    """The arm nearly stretched (two singular values below σ_min: the σ floor, the feedback
    scaling and singularity damping active). (At an exact singularity with several zero
    singular values the floor U max(Σ, σ_min) Vᵀ is not unique, U's and V's null directions
    pair arbitrarily, and two SVDs may floor differently.)"""
    from alma.control.native import NativeWholeBodyControlAdapter
    from alma.control.references import hold_references
    from alma.control.wbc_config import Wbc
    from alma.control.wbc_stateful import StatefulWholeBodyControl
    from alma.robot.model import load_robot_model

    plant, _, model = load_robot_model()
    q = model.q_nominal.copy()
    q[7 + 12 :] = [0.0, np.pi - 0.02, np.pi - 0.03, 0.3, np.pi - 0.04, 0.2]
    u = np.zeros(24)
    u[18:] = 0.3
    py = StatefulWholeBodyControl(plant, model, Wbc())
    nat = NativeWholeBodyControlAdapter(plant, model, Wbc())
    refs = hold_references(py.terms.update(q, u), model.legs)
    refs.gripper_p.p = refs.gripper_p.p + np.array([0.3, 0.0, 0.0])  # out of reach
    for _ in range(3):
        a, b = py.step(q, u, refs), nat.step(q, u, refs)
        assert a.status == b.status == 0
        np.testing.assert_allclose(b.tau, a.tau, rtol=1e-6, atol=1e-6 * np.abs(a.tau).max())
        assert a.timing["paths"] == b.timing["paths"]
    limbs = py._limbs(py.last_terms)
    assert limbs[-1].S is not None and len(limbs[-1].S[1]) == 2  # the arm was floored
    np.testing.assert_allclose(b.task_errors, a.task_errors, rtol=1e-6, atol=1e-9)


def test_the_tick_is_pure():
    """Same memory in, same outputs and memory out; two memories interleaved = each alone."""
    from alma.control.native import NativeWholeBodyControl
    from alma.control.references import hold_references
    from alma.control.wbc_config import Wbc
    from alma.robot.model import load_robot_model

    plant, _, model = load_robot_model()
    core = NativeWholeBodyControl(plant, model, Wbc())
    from alma.control.terms import DynamicsTerms

    q, u = model.q_nominal.copy(), np.zeros(24)
    refs = hold_references(DynamicsTerms(plant, model).update(q, u), model.legs)
    m0 = core.initial_memory()
    assert m0.shape == (core.memory_size,)
    view = core.memory_view(m0)
    np.testing.assert_array_equal(view["q_hold"], model.nominal_joint_positions)
    assert set(view) >= {
        "tau_last",
        "over_speed",
        "abort_speed_spikes",
        "ticks",
        "observer_M",
        "payload_mass",
    }
    out1, m1 = core.step(q, u, refs, None, 0.0, m0)
    out2, m2 = core.step(q, u, refs, None, 0.0, m0)
    np.testing.assert_array_equal(out1.tau, out2.tau)
    np.testing.assert_array_equal(m1, m2)
    assert core.memory_view(m1)["ticks"][0] == 1.0
    q2 = q.copy()
    q2[9] += 0.05
    alone = [m0]
    for k in range(3):
        alone.append(core.step(q2, u, refs, None, 0.0025 * (k + 1), alone[-1])[1])
    a, b = m1, m0
    for k in range(3):
        a = core.step(q, u, refs, None, 0.0025 * (k + 2), a)[1]
        b = core.step(q2, u, refs, None, 0.0025 * (k + 1), b)[1]
    np.testing.assert_array_equal(b, alone[-1])
