"""Tests of the hierarchical QP core (alma.control.hqp; the compiled cascade too) against the
independent reference of `hqp_reference` (every level over the full ξ, no nullspace)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from alma.common import qp as qp_backends
from alma.control.hqp import HierarchicalQP, Task
from alma.control.hqp_bench import build_problem
from tests.control.hqp_reference import (
    TAU,
    _stack,
    assert_lexicographic,
    level_objective,
    random_hierarchy,
    reference_cascade,
    solve,
)

PY_SOLVERS = ["quadprog", "daqp"]
SOLVERS = PY_SOLVERS + ["native"]  # "native": the compiled cascade (alma._native, eiquadprog)


# ----------------------------------------------------------------------------- properties
hier = st.tuples(st.integers(0, 2**31 - 1), st.integers(5, 20), st.integers(2, 4))


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(hier, st.sampled_from(SOLVERS), st.booleans())
def test_lexicographic_optimality_vs_full_space_reference(params, solver, fast):
    seed, n, L = params
    levels = random_hierarchy(seed, n, L)
    res = solve(levels, n, solver=solver, fast_paths=fast)
    fref, _ = reference_cascade(levels, n)
    assert_lexicographic(levels, n, res, fref)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(4, 8), st.sampled_from(SOLVERS))
def test_two_levels_vs_slsqp(seed, n, solver):
    """Second, QP-solver-independent reference (SciPy SLSQP) on small two-level problems:
    level 0 from scratch; level 1 given our level-0 values (A_0ξ and C_0ξ ≤ max(C_0ξ*, d_0))."""
    levels = random_hierarchy(seed, n, 2, p_weight=0.0)
    res = solve(levels, n, solver=solver)
    assert res.ok
    xi = res.xi
    s0 = _stack(levels[0], n)
    m0 = s0["C"].shape[0]

    def f0(x):
        return np.sum((s0["A"] @ x[:n] - s0["b"]) ** 2) + x[n:] @ x[n:]

    cons0 = (
        [
            {
                "type": "ineq",
                "fun": lambda x: x[n:] - (s0["C"] @ x[:n] - s0["d"]),
                "jac": lambda x: np.hstack([-s0["C"], np.eye(m0)]),
            }
        ]
        if m0
        else []
    )
    r0 = scipy.optimize.minimize(
        f0,
        np.zeros(n + m0),
        method="SLSQP",
        constraints=cons0,
        options={"ftol": 1e-15, "maxiter": 1000},
    )
    assume(r0.success)
    f0_ref = level_objective(levels[0], r0.x[:n], n)
    assert level_objective(levels[0], xi, n) == pytest.approx(f0_ref, rel=1e-6, abs=1e-7)
    ub0 = np.maximum(s0["C"] @ xi, s0["d"])
    cons1 = []
    if s0["A"].shape[0]:
        cons1.append({"type": "eq", "fun": lambda x: s0["A"] @ (x - xi), "jac": lambda x: s0["A"]})
    if m0:
        cons1.append(
            {"type": "ineq", "fun": lambda x: ub0 - s0["C"] @ x, "jac": lambda x: -s0["C"]}
        )
    # started at our point: SLSQP can only find a better one if ours is not optimal
    r1 = scipy.optimize.minimize(
        lambda x: level_objective(levels[1], x, n),
        xi,
        method="SLSQP",
        constraints=cons1,
        options={"ftol": 1e-15, "maxiter": 1000},
    )
    viol = max(
        [0.0]
        + [
            float(np.abs(c["fun"](r1.x)).max())
            if c["type"] == "eq"
            else float(max(0.0, -c["fun"](r1.x).min()))
            for c in cons1
        ]
    )
    assume(viol < 1e-10)
    f1 = level_objective(levels[1], xi, n)
    assert f1 <= level_objective(levels[1], r1.x, n) + 1e-7 + 1e-7 * abs(f1)


def _pinv_abs(M, tol):
    U, s, Vt = np.linalg.svd(M, full_matrices=False)
    keep = s > tol
    return (Vt[keep].T / s[keep]) @ U[:, keep].T


@settings(max_examples=150, deadline=None)
@given(hier, st.sampled_from(SOLVERS))
def test_equality_only_matches_pseudoinverse_cascade(params, solver):
    """Siciliano–Slotine: x_k = x_{k−1} + (A_k N_{k−1})⁺(b_k − A_k x_{k−1}),
    N_k = N_{k−1} − (A_k N_{k−1})⁺ A_k N_{k−1}."""
    seed, n, L = params
    rng = np.random.default_rng(seed)
    levels = []
    for k in range(L):
        me = int(rng.integers(1, n // 2 + 3))
        A = rng.standard_normal((me, n))
        if me >= 2 and rng.random() < 0.4:
            r0 = int(rng.integers(1, me))
            A = rng.standard_normal((me, r0)) @ rng.standard_normal((r0, n))
        levels.append([Task(f"eq{k}", A=A, b=rng.standard_normal(me))])
    x, P = np.zeros(n), np.eye(n)
    for (t,) in levels:
        AN = t.A @ P
        AN_pinv = _pinv_abs(AN, 1e-9 * np.linalg.norm(t.A))
        x = x + AN_pinv @ (t.b - t.A @ x)
        P = P - AN_pinv @ AN
    res = solve(levels, n, solver=solver)
    assert res.ok
    assert all(rep.path in ("closed-form", None) for rep in res.levels)
    np.testing.assert_allclose(res.xi, x, atol=1e-8 * max(1.0, np.abs(x).max()))


@settings(max_examples=60, deadline=None)
@given(hier, st.booleans())
def test_quadprog_and_daqp_agree(params, fast):
    seed, n, L = params
    levels = random_hierarchy(seed, n, L)
    rq = solve(levels, n, solver="quadprog", fast_paths=fast)
    rd = solve(levels, n, solver="daqp", fast_paths=fast)
    rn = solve(levels, n, solver="native", fast_paths=fast)
    assert rq.ok and rd.ok and rn.ok
    for level in levels:
        fq, fd = level_objective(level, rq.xi, n), level_objective(level, rd.xi, n)
        assert fq == pytest.approx(fd, rel=1e-6, abs=1e-6)
        assert level_objective(level, rn.xi, n) == pytest.approx(fq, rel=1e-6, abs=1e-6)
    # the compiled cascade is quadprog's configuration: the same path at every level
    assert [r.path for r in rn.levels] == [r.path for r in rq.levels]


# ----------------------------------------------------------------------------- exact cases
@pytest.mark.parametrize("solver", SOLVERS)
def test_infeasible_pair_gives_minimum_violation_slacks(solver):
    box = Task("box", C=np.array([[1.0], [-1.0]]), d=np.array([-1.0, -1.0]))  # x ≤ −1, x ≥ 1
    res = solve([[box], [Task("x=5", A=np.array([[1.0]]), b=np.array([5.0]))]], 1, solver=solver)
    assert res.ok
    assert res.xi[0] == pytest.approx(0.0, abs=1e-8)  # stays put for the lower level
    np.testing.assert_allclose(res.levels[0].slacks, [1.0, 1.0], atol=1e-8)
    assert res.levels[0].objective == pytest.approx(2.0, abs=1e-7)
    assert res.levels[1].residual == pytest.approx(5.0, abs=1e-7)


@pytest.mark.parametrize("solver", SOLVERS)
def test_weighted_slacks_and_same_level_tradeoff(solver):
    # 4(x+1)² + (1−x)² → x = −0.6, slacks 0.4 / 1.6
    t = Task("w", C=np.array([[1.0], [-1.0]]), d=np.array([-1.0, -1.0]), weight=[4.0, 1.0])
    res = solve([[t]], 1, solver=solver)
    assert res.xi[0] == pytest.approx(-0.6, abs=1e-8)
    np.testing.assert_allclose(res.levels[0].slacks, [0.4, 1.6], atol=1e-8)
    # x = 1 and x ≤ 0 in the same level: (x−1)² + max(0,x)² → x = 1/2
    t = Task("mix", A=[[1.0]], b=[1.0], C=[[1.0]], d=[0.0])
    res = solve([[t]], 1, solver=solver)
    assert res.xi[0] == pytest.approx(0.5, abs=1e-7)
    assert res.levels[0].slacks[0] == pytest.approx(0.5, abs=1e-7)
    assert res.levels[0].path == "qp"


@pytest.mark.parametrize("solver", SOLVERS)
def test_two_dimensional_cases_by_hand(solver):
    # level 0: x1 + x2 = 2 ; level 1: x1 = 3  →  (3, −1)
    r = solve(
        [[Task("sum", A=[[1.0, 1.0]], b=[2.0])], [Task("x1", A=[[1.0, 0.0]], b=[3.0])]],
        2,
        solver=solver,
    )
    np.testing.assert_allclose(r.xi, [3.0, -1.0], atol=1e-10)
    assert [lv.nullspace_dim for lv in r.levels] == [1, 0]
    # level 0: x2 ≥ 0 ; level 1: x1 + x2 = 2, x1 − x2 = 4  →  (3, 0), objective 2
    r = solve(
        [
            [Task("x2>=0", C=[[0.0, -1.0]], d=[0.0])],
            [Task("eqs", A=[[1.0, 1.0], [1.0, -1.0]], b=[2.0, 4.0])],
        ],
        2,
        solver=solver,
    )
    np.testing.assert_allclose(r.xi, [3.0, 0.0], atol=2 * TAU)  # x2 ≥ −τ for level 1
    assert r.levels[1].objective == pytest.approx(2.0, abs=1e-7)
    # level 0: x1 ≤ 1 ; level 1: x = (2, 2) (closed form violates → LDP keeps x2 = 2)
    r = solve(
        [[Task("x1<=1", C=[[1.0, 0.0]], d=[1.0])], [Task("x=(2,2)", A=np.eye(2), b=[2.0, 2.0])]],
        2,
        solver=solver,
    )
    np.testing.assert_allclose(r.xi, [1.0, 2.0], atol=2 * TAU)
    # same-level weights: 1·(x1−0)² + 9·(x1−4)² → x1 = 3.6 ; x2 free → 0 (min-norm)
    r = solve(
        [[Task("a", A=[[1.0, 0.0]], b=[0.0]), Task("b", A=[[1.0, 0.0]], b=[4.0], weight=9.0)]],
        2,
        solver=solver,
    )
    np.testing.assert_allclose(r.xi, [3.6, 0.0], atol=1e-10)
    assert r.levels[0].rank == 1


@pytest.mark.parametrize("solver", SOLVERS)
def test_empty_nullspace_skips_lower_levels(solver):  # (a level may also be a bare Task)
    r = solve(
        [
            Task("fix", A=np.eye(3), b=[1.0, 2.0, 3.0]),
            Task("lower", A=[[1.0, 1.0, 1.0]], b=[0.0], C=[[1.0, 0, 0]], d=[0.0]),
        ],
        3,
        solver=solver,
    )
    assert r.ok
    np.testing.assert_allclose(r.xi, [1.0, 2.0, 3.0])
    assert r.levels[1].status == "skipped"
    assert r.levels[1].residual == pytest.approx(6.0)
    np.testing.assert_allclose(r.levels[1].slacks, [1.0])


@pytest.mark.parametrize("solver", SOLVERS)
def test_task_already_fixed_above_gets_rank_zero(solver):
    A = np.array([[1.0, 2.0, 0.0]])
    r = solve(
        [
            [Task("t", A=A, b=[1.0])],
            [Task("same", A=3 * A, b=[7.0])],
            [Task("rest", A=np.eye(3), b=[0.0, 0.0, 5.0])],
        ],
        3,
        solver=solver,
    )
    assert r.ok and r.levels[1].rank == 0
    assert A @ r.xi == pytest.approx([1.0])
    assert r.xi[2] == pytest.approx(5.0)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("feet,grip", [(4, False), (2, False), (4, True)])
def test_alma_shaped_problem(seed, feet, grip):
    levels, n = build_problem(np.random.default_rng(seed), feet, grip)
    fref, _ = reference_cascade(levels, n)
    results = {s: solve(levels, n, solver=s) for s in SOLVERS}
    for res in results.values():
        assert_lexicographic(levels, n, res, fref, rtol=1e-7, atol=1e-6)
        eom, ncm, tau, speed, fc = levels[0]
        assert np.abs(eom.A @ res.xi - eom.b).max() < 1e-7
        assert np.abs(ncm.A @ res.xi - ncm.b).max() < 1e-7
        for t in (tau, speed, fc):  # feasible up to the documented τ·(1 + |d|) per level below
            assert np.all(t.C @ res.xi - t.d <= 3 * TAU * (1 + np.abs(t.d)))
    np.testing.assert_allclose(results["quadprog"].xi, results["daqp"].xi, atol=1e-6)
    np.testing.assert_allclose(results["native"].xi, results["quadprog"].xi, atol=1e-6)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**31 - 1), st.sampled_from([(4, False), (2, False), (4, True)]))
def test_alma_shaped_with_speed_rows_binding(seed, shape):
    """The joint_speed_limits rows of priority 1, some of them made to bind (a bound at ξ*'s
    own q̈ minus a little): every backend stays lexicographically optimal against the
    reference, and the binding speed rows hold up to the tolerance."""
    rng = np.random.default_rng(seed)
    levels, n = build_problem(rng, *shape)
    speed = levels[0][3]
    assert speed.name == "joint_speed_limits"
    free = solve(levels, n, solver="quadprog").xi
    pick = rng.random(speed.C.shape[0]) < 0.3  # these rows now cut into the free optimum
    d = speed.d.copy()
    d[pick] = np.minimum(d[pick], speed.C[pick] @ free - rng.uniform(0.0, 0.5, pick.sum()))
    levels[0][3] = Task("joint_speed_limits", C=speed.C, d=d)
    fref, _ = reference_cascade(levels, n)
    for solver in SOLVERS:
        res = solve(levels, n, solver=solver)
        assert res.ok, (solver, res.message)
        assert_lexicographic(levels, n, res, fref, rtol=1e-6, atol=1e-5)


# ----------------------------------------------------------------------------- failures
def _needs_qp_at_level1():
    top = [Task("sum", A=[[1.0, 1.0]], b=[2.0])]  # closed form: (1, 1)
    low = [Task("pull", A=[[1.0, 0.0]], b=[3.0]), Task("cap", C=[[1.0, 0.0]], d=[-5.0])]
    return [top, low]


def test_backend_failure_is_reported_with_solution_of_levels_above():
    calls = []
    broken = lambda H, f, G, h: (calls.append(H.shape), (None, "forced failure"))[1]  # noqa
    res = solve(_needs_qp_at_level1(), 2, solver=broken)
    assert calls and not res.ok and res.failed_level == 1
    assert "'pull'" in res.message and "'cap'" in res.message and "forced failure" in res.message
    np.testing.assert_allclose(res.xi, [1.0, 1.0], atol=1e-12)  # level 0's solution
    assert res.levels[0].status == "optimal" and res.levels[1].status == "failed"
    assert res.levels[1].message == "forced failure"
    assert res.levels[1].residual == pytest.approx(2.0) and res.levels[1].slacks[0] == 6.0


@pytest.mark.parametrize("solver", PY_SOLVERS)
def test_real_adapters_report_failures(monkeypatch, solver):
    if solver == "quadprog":

        def boom(*a, **k):
            raise ValueError("constraints are inconsistent, no solution")

        monkeypatch.setattr(qp_backends._quadprog, "solve_qp", boom)
    else:
        monkeypatch.setattr(
            qp_backends._daqp, "solve", lambda H, f, *a, **k: (np.zeros(len(f)), 0.0, -1, {})
        )
    res = solve(_needs_qp_at_level1(), 2, solver=solver)
    assert not res.ok and res.failed_level == 1
    assert solver in res.message and ("inconsistent" in res.message or "infeasible" in res.message)
    np.testing.assert_allclose(res.xi, [1.0, 1.0], atol=1e-12)
    assert np.all(np.isfinite(res.xi))


def test_level0_failure_returns_zero_and_bad_points_are_rejected():
    levels = [[Task("cap", C=[[1.0]], d=[-1.0]), Task("floor", C=[[-1.0]], d=[-1.0])]]
    res = solve(levels, 1, solver=lambda H, f, G, h: (None, "nope"))
    assert not res.ok and res.failed_level == 0 and res.xi.tolist() == [0.0]
    res = solve(levels, 1, solver=lambda H, f, G, h: (np.full(len(f), np.nan), None))
    assert not res.ok and "not finite" in res.message and np.isfinite(res.xi).all()
    # a back-end returning a point that breaks a higher-priority inequality is caught
    lv = [
        [Task("x<=0", C=[[1.0, 0.0]], d=[0.0])],
        [Task("x=1", A=[[1.0, 0.0]], b=[1.0], C=[[0.0, 1.0]], d=[-1.0])],
    ]
    res = solve(lv, 2, solver=lambda H, f, G, h: (np.full(len(f), 10.0), None))
    assert not res.ok and res.failed_level == 1 and "higher-priority" in res.message


def test_input_validation_names_the_task():
    with pytest.raises(ValueError, match="'bad'.*A.*non-finite"):
        Task("bad", A=[[1.0, np.nan]], b=[0.0])
    with pytest.raises(ValueError, match="'bad'.*d.*non-finite"):
        Task("bad", C=[[1.0, 0.0]], d=[np.inf])
    with pytest.raises(ValueError, match="'short'.*b must have shape"):
        Task("short", A=np.eye(2), b=[1.0])
    with pytest.raises(ValueError, match="'cols'.*columns"):
        Task("cols", A=np.eye(2), b=[1.0, 1.0], C=np.eye(3), d=np.zeros(3))
    with pytest.raises(ValueError, match="'neg'.*weights"):
        Task("neg", A=np.eye(2), b=[1.0, 1.0], weight=-1.0)
    with pytest.raises(ValueError, match="'wide'.*n = 3"):
        solve([[Task("wide", A=np.eye(2), b=[0.0, 0.0])]], 3)
    t = Task("mutated", A=np.eye(2), b=[1.0, 1.0])
    t.b[1] = np.nan  # modified after construction
    with pytest.raises(ValueError, match="'mutated'.*b.*non-finite"):
        solve([[Task("ok", C=[[1.0, 0.0]], d=[1.0])], [t]], 2)
    with pytest.raises(ValueError, match="unknown QP solver"):
        HierarchicalQP(2, solver="cvxopt")


def test_a_feasible_level_daqp_calls_infeasible_is_solved_exactly():
    """A hierarchy recorded in the `pace` scenario: DAQP declares the lowest level's QP
    infeasible although z = 0 is feasible (44 rows active at margins ~1e-10). The backend
    hands it to Goldfarb–Idnani; the result is lexicographically optimal."""
    from pathlib import Path

    from alma.common import qp as qp_backends

    data = np.load(Path(__file__).parent / "data" / "pace_daqp_false_infeasible.npz")
    n = int(data["n"])
    levels = []
    for k in range(3):
        w = data[f"w{k}"]
        levels.append(
            [
                Task(
                    str(data[f"name{k}"]),
                    A=data[f"A{k}"],
                    b=data[f"b{k}"],
                    C=data[f"C{k}"],
                    d=data[f"d{k}"],
                    weight=float(w[0]) if w.size == 1 else w,
                )
            ]
        )
    before = qp_backends.RESCUES["quadprog"]
    rd = solve(levels, n, solver="daqp", reg=float(data["reg"]))
    rq = solve(levels, n, solver="quadprog", reg=float(data["reg"]))
    assert rd.ok and rq.ok, rd.message
    assert qp_backends.RESCUES["quadprog"] > before
    assert_lexicographic(levels, n, rd)
    rn = solve(levels, n, solver="native", reg=float(data["reg"]))  # Goldfarb–Idnani, compiled
    assert rn.ok, rn.message
    # quadprog alone gets within 1e-4 of the second level's optimum (its ε-regularised H leaves
    # a small bias that 3 proximal steps do not remove on this degenerate level)
    for a, b, c in zip(rd.levels[:2], rq.levels[:2], rn.levels[:2]):
        assert a.objective == pytest.approx(b.objective, rel=1e-4, abs=1e-9)
        assert a.objective <= b.objective + 1e-9
        assert a.objective == pytest.approx(c.objective, rel=1e-4, abs=1e-9)  # (the same algorithm)
        assert a.objective <= c.objective + 1e-9
