"""The independent reference of the HQP tests: every level solved over the full ξ (no
nullspace): higher equality values fixed through an SVD row basis, higher inequalities as
C_j ξ ≤ bound, the level's own softened problem as a QP in (ξ, w); random hierarchies
(rank-deficient, infeasible and weighted levels) and the lexicographic-optimality check."""

from __future__ import annotations

import numpy as np
import pytest
import quadprog

from alma.control.hqp import Task
from alma.control.hqp import solve as hqp_solve
from alma.control.native_hqp import solve_native

TAU = 1e-8


def solve(levels, n, *, solver="daqp", **kw):
    """The Python cascade with a back-end, or the compiled one (solver="native")."""
    if solver == "native":
        kw.pop("validate", None)
        return solve_native(levels, n, **kw)
    return hqp_solve(levels, n, solver=solver, **kw)


# ----------------------------------------------------------------------------- helpers
def _stack(level, n):
    rows = {k: [] for k in ("A", "b", "C", "d", "wa", "wc")}
    for t in level:
        me, mi = t.A.shape[0], t.C.shape[0]
        w = np.broadcast_to(np.asarray(t.weight, float), (me + mi,))
        rows["A"].append(t.A), rows["b"].append(t.b), rows["C"].append(t.C)
        rows["d"].append(t.d), rows["wa"].append(w[:me]), rows["wc"].append(w[me:])
    out = {k: np.concatenate(v) if v else np.zeros(0) for k, v in rows.items()}
    out["A"] = out["A"].reshape(-1, n)
    out["C"] = out["C"].reshape(-1, n)
    return out


def level_objective(level, xi, n):
    """ω-weighted ‖Aξ − b‖² + ‖max(0, Cξ − d)‖² of one level at ξ."""
    s = _stack(level, n)
    ea = s["A"] @ xi - s["b"]
    w = np.maximum(s["C"] @ xi - s["d"], 0.0)
    return float(s["wa"] @ ea**2 + s["wc"] @ w**2)


def _reference_level(level, n, E_rows, ineq_C, ineq_ub, xi_prev):
    """One level over the full (ξ, w) with quadprog: min ω‖Aξ−b‖² + ω‖w‖² s.t. Cξ − d ≤ w,
    E ξ = E ξ_prev (higher equality rows, SVD row basis), C_j ξ ≤ ub_j (higher rows)."""
    s = _stack(level, n)
    sa, sc = np.sqrt(s["wa"]), np.sqrt(s["wc"])
    Aw, bw = s["A"] * sa[:, None], s["b"] * sa
    Cw, dw = s["C"] * sc[:, None], s["d"] * sc
    mi = Cw.shape[0]
    nv = n + mi
    delta = 1e-10 * max(1.0, np.sum(Aw**2) / n)
    H = np.eye(nv)
    H[:n, :n] = Aw.T @ Aw + delta * np.eye(n)
    a = np.zeros(nv)
    a[:n] = Aw.T @ bw
    cons, rhs, meq = [], [], 0
    if E_rows:
        S = np.vstack(E_rows)
        _, sv, Vt = np.linalg.svd(S)
        E = Vt[: int(np.sum(sv > 1e-9 * max(np.linalg.norm(S), 1e-300)))]
        u = E @ xi_prev
        for row, ui in zip(E, u):
            cons.append(np.r_[row, np.zeros(mi)]), rhs.append(ui)
        meq = len(cons)
        # ‖Eξ − u‖² vanishes on the feasible set: adding it only improves conditioning
        H[:n, :n] += E.T @ E
        a[:n] += E.T @ u
    for Cj, ubj in zip(ineq_C, ineq_ub):  # -C_j ξ ≥ -ub_j
        for row, ub in zip(Cj, ubj):
            cons.append(np.r_[-row, np.zeros(mi)]), rhs.append(-ub)
    for i in range(mi):  # w_i - Cw_i ξ ≥ -dw_i
        g = np.zeros(nv)
        g[:n], g[n + i] = -Cw[i], 1.0
        cons.append(g), rhs.append(-dw[i])
    x = np.zeros(nv)
    for _ in range(3):  # Tikhonov δ‖ξ‖², then proximal refinements δ‖ξ − ξ_prev‖²
        ap = a.copy()
        ap[:n] += delta * x[:n]
        if cons:
            x = quadprog.solve_qp(H, ap, np.array(cons).T, np.array(rhs), meq)[0]
        else:
            x = np.linalg.solve(H, ap)
    return x[:n], s, Aw


def reference_cascade(levels, n, anchor=None, rooms=(1e-10, 1e-9, TAU)):
    """Independent full-space lexicographic solve; returns the per-level optimal values.

    anchor=None: chain the reference's own level optima (higher equality values A_jξ* and
    C_jξ ≤ d_j + w*_j + τ). anchor=ξ: level k is solved given *that* point's higher-level
    values (A_jξ = A_j anchor, C_jξ ≤ max(C_j anchor, d_j)) — the conditional optimum
    that the anchor's level k must attain (no amplification of higher-level round-off).
    """
    E_rows, ineq_C, ineq_ub = [], [], []
    xi_prev = np.zeros(n) if anchor is None else anchor
    fvals = []
    for level in levels:
        if anchor is None:  # re-centre: quadprog may leave ξ_prev outside by round-off
            for j, (Cj, ubj) in enumerate(zip(ineq_C, ineq_ub)):
                assert (Cj @ xi_prev - ubj).max(initial=0.0) < 1e-7
                ineq_ub[j] = np.maximum(ubj, Cj @ xi_prev + TAU)
        if anchor is None:
            xi, s, Aw = _reference_level(level, n, E_rows, ineq_C, ineq_ub, xi_prev)
        else:  # exactly the anchor's higher slacks, plus the smallest room GI accepts
            for room in rooms:
                ubs = [ub + room * (1.0 + np.abs(ub)) for ub in ineq_ub]
                try:
                    xi, s, Aw = _reference_level(level, n, E_rows, ineq_C, ubs, xi_prev)
                    break
                except ValueError:
                    continue
            else:
                raise AssertionError("reference QP infeasible")
        fvals.append(level_objective(level, xi, n))
        ineq_C.append(s["C"])
        if anchor is None:
            w = np.maximum(s["C"] @ xi - s["d"], 0.0)
            ineq_ub.append(s["d"] + w + TAU * (1.0 + np.abs(s["d"])))
        else:
            ineq_ub.append(np.maximum(s["C"] @ anchor, s["d"]))
        if Aw.shape[0]:
            E_rows.append(Aw)
        if anchor is None:
            xi_prev = xi
    return fvals, xi_prev


def _rand_matrix(rng, m, n, rank):
    """m × n matrix of the given rank, nonzero singular values in [0.3, 3] (tasks in a WBC
    are conditioned too — ALMA clamps Jacobian singular values, Sec. IV-C)."""
    if m == 0:
        return np.zeros((0, n))
    U = np.linalg.qr(rng.standard_normal((m, rank)))[0]
    V = np.linalg.qr(rng.standard_normal((n, rank)))[0]
    return (U * rng.uniform(0.3, 3.0, rank)) @ V.T


def random_hierarchy(seed, n, n_levels, p_defic=0.3, p_infeas=0.3, p_weight=0.3):
    rng = np.random.default_rng(seed)
    x0 = rng.standard_normal(n)
    levels, earlier_rows = [], []
    for k in range(n_levels):
        level = []
        for j in range(int(rng.integers(1, 3))):
            me = int(rng.integers(0, n // 2 + 3))
            mi = int(rng.integers(0, n + 1))
            if me + mi == 0:
                me = 1
            r0 = min(me, n)
            if me >= 2 and rng.random() < p_defic:  # rank-deficient A
                r0 = int(rng.integers(1, min(me, n)))
            A = _rand_matrix(rng, me, n, r0)
            if me and earlier_rows and rng.random() < 0.3:  # row already fixed above
                A[0] = earlier_rows[int(rng.integers(len(earlier_rows)))]
            b = rng.standard_normal(me) * 2.0
            C = rng.standard_normal((mi, n))
            d = C @ x0 + rng.uniform(-0.5, 1.0, mi)  # mostly feasible around x0
            if rng.random() < p_infeas:  # contradictory pair
                c = rng.standard_normal(n)
                gap = rng.uniform(0.1, 2.0)
                C = np.vstack([C, c, -c])
                d = np.r_[d, c @ x0 - gap, -(c @ x0) - gap]
            w = 1.0
            if rng.random() < p_weight:
                w = rng.uniform(0.2, 5.0, me + C.shape[0])
            level.append(
                Task(
                    f"L{k}T{j}",
                    A=A if me else None,
                    b=b if me else None,
                    C=C if C.shape[0] else None,
                    d=d if C.shape[0] else None,
                    weight=w,
                )
            )
            earlier_rows.extend(A)
        levels.append(level)
    return levels


def assert_lexicographic(levels, n, res, fref=None, rtol=1e-6, atol=1e-6, rtol_chain=1e-4):
    """Lexicographic optimality of res.xi.

    (1) level 0 against the independent reference, (2) every level k against the reference's
    optimum *given res.xi's higher-level values* (tight), (3) every level against the
    reference's own chained cascade (loose: round-off of level j is amplified below it).
    """
    assert res.ok, res.message
    xi = res.xi
    assert np.all(np.isfinite(xi))
    if fref is None:
        fref, _ = reference_cascade(levels, n)
    # conditional optimum with room r on the higher rows, at two rooms: degenerate levels can
    # be very sensitive to it, so extrapolate linearly to r = 0 (the cascade gives no room
    # beyond its own ≤ τ-per-level on the rows it made active)
    r1, r2 = 1e-10, 1e-9
    f1, _ = reference_cascade(levels, n, anchor=xi, rooms=(r1, 1e-8))
    f2, _ = reference_cascade(levels, n, anchor=xi, rooms=(r2, 1e-8))
    for k, level in enumerate(levels):
        f = level_objective(level, xi, n)
        sens = max(f1[k] - f2[k], 0.0) / (r2 - r1)  # d(optimum)/d(room on higher rows)
        f0 = f1[k] + sens * r1
        # the higher levels' values are only kept to within ~τ by design: allow sens·τ
        tol = atol + rtol * abs(f0) + sens * TAU
        assert f <= f0 + tol, ("not optimal given the levels above", k, f, f0, sens)
        assert f2[k] <= f + tol, ("reference failed", k, f, f2[k])
        chain_tol = atol + (rtol if k == 0 else rtol_chain) * abs(fref[k]) + 10 * sens * TAU
        assert abs(f - fref[k]) <= chain_tol, ("differs from chained reference", k, f, fref[k])
        rep = res.levels[k]
        if rep.status == "optimal":  # lower levels did not degrade this level
            assert rep.objective == pytest.approx(f, rel=1e-6, abs=1e-6)
