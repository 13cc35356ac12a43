"""Hierarchical (lexicographic) QP — the whole-body controller's optimisation core.

ALMA Sec. IV (Bellicoso et al. 2019) solves a cascade of prioritised tasks for
ξ = [u̇; λ]; each task holds equalities ``A ξ = b`` and inequalities ``C ξ ≤ d``. Following
Bellicoso et al. 2016 / de Lasa et al. 2010, level k (0-based here; the paper's priority
k+1) is solved in the nullspace of the levels above it: ξ = ξ*_{k−1} + Z_{k−1} z and

    min_{z, w}  ‖A_k(ξ*_{k−1} + Z_{k−1} z) − b_k‖² + ‖w‖²
    s.t.        C_k(ξ*_{k−1} + Z_{k−1} z) − d_k ≤ w                      (own rows, softened)
                C_j(ξ*_{k−1} + Z_{k−1} z) − d_j ≤ w*_j + τ_j,  j < k      (higher rows, kept)

then Z_k = Z_{k−1} N(A_k Z_{k−1}) (Z_{−1} = I, ξ*_{−1} = 0). Row weights ω (``Task.weight``)
multiply the squared terms, i.e. rows of A, b (and of C, d in the slack term) are scaled by √ω.

Conventions and subtleties:

* **Slacks are free** (no w ≥ 0): minimising ‖w‖² subject to w ≥ Cξ − d already gives
  w = max(0, Cξ − d) (a satisfied row never takes a negative slack, w = 0 is cheaper), and it
  saves constraints. Reported slacks are max(0, C ξ* − d) in the task's own units: for
  infeasible inequalities they are the minimum (ω-weighted least-squares) violation.
* **τ_j = feas_tol·(1 + |d_j|)** is added to every inequality handed down to lower levels so
  that degenerate optimal sets stay feasible under round-off, and each handed-down row keeps
  a margin ≥ τ_j at the current ξ* (a row made active by a level is re-relaxed by τ_j, so
  that z = 0 stays strictly feasible for the next QP). A higher inequality can thus end up
  violated beyond its optimal slack by ≤ τ_j per level below it, plus the QP's feasibility
  error (verified ≤ τ_j): ~1e-8 relative with the default feas_tol. Own rows count as
  satisfied (w = 0) up to τ in the closed-form check.
* **Violated rows become equalities**: an own row with w*_i > 10·τ_i satisfies
  C_i ξ − d_i = w*_i on the whole optimal set of its level (a smaller value would shrink the
  slack), so its direction is removed from the nullspace handed down (as Escande et al.'s
  HQP do) instead of being kept as a degenerate inequality pair.
* **Rank decisions**: N(A_k Z) comes from a column-pivoted QR of (√ω A_k Z)ᵀ (LAPACK dgeqp3,
  ~3x cheaper than an SVD at these sizes); |R_ii| ≤ rank_tol·‖√ω A_k‖_F counts as zero. The
  threshold is relative to the *unprojected* task, so a task already fixed by higher levels
  (A_k Z = round-off) gets rank 0 instead of amplifying noise.
* **Full QP in task-space coordinates**: with the factorisation above, z = T v + N t where
  v are the (whitened) values of the level's equality rows, ‖√ω(A_k ξ − b_k)‖² = ‖v − c‖² +
  const, and t spans N(A_k Z). The QP in (v, t, w) has H = diag(I, εI, I): perfectly scaled
  however ill-conditioned A_k Z is (that moves into the constraint rows).
* **Regularisation**: only the nullspace directions t — which the level's objective does
  not see except through slacks — get ε = ``reg`` (relative to the unit curvature of v and
  w), making H ≻ 0 for quadprog and choosing the t closest to ξ*_{k−1}. Its bias on the
  slacks is removed by proximal refinement (re-solve with ε‖t − t_prev‖², same H) up to
  ``prox_steps`` times until the step is below 1e-8 relative. DAQP gets ε = 0 and handles
  the singular H with its own proximal-point iterations (``needs_pd = False``). The
  closed-form and least-distance paths are unregularised.
* **Repeated rows** are merged before calling quadprog (it can loop forever on them).
* **Fast paths** (exact; ``fast_paths=True``): the minimisers of the equality part are
  exactly z_ls + N t (z_ls: minimum-norm least squares). (1) If z_ls satisfies every
  inequality (own rows within τ, higher rows exactly) it is optimal — in particular a level
  with no inequalities anywhere is solved in closed form. (2) Else a least-distance QP
  min ½‖t‖² s.t. all rows hard (own rows without τ) is tried in that affine set; if
  feasible, both parts of the objective sit at their individual minima, hence optimal.
  (3) Otherwise the full QP above.
* Every QP status is checked and the returned point re-verified against the higher-level
  inequalities. A failing level is reported and the cascade stops, returning the solution
  of the levels above it (ξ = 0 if level 0 fails). Non-finite inputs raise ValueError naming
  the task; a NaN never reaches the result.
"""

from __future__ import annotations

import math
import time
from typing import Sequence, Union

import numpy as np

from alma.common.qp import QPBackend, get_backend
from alma.control.hqp_factor import LevelFactor
from alma.control.hqp_paths import _EMPTY, LevelPaths, _c_norm2
from alma.control.hqp_task import HQPResult, LevelReport, Task

__all__ = ["Task", "LevelReport", "HQPResult", "HierarchicalQP", "solve"]


class HierarchicalQP(LevelPaths):
    """Strict-priority cascade solver for ξ ∈ Rⁿ (see the module docstring for the maths).

    ``solver``: "quadprog" | "daqp" | callable ``(H, f, G, h) -> (x | None, None | message)``
    solving min ½xᵀHx + fᵀx s.t. Gx ≤ h. ``reg``: Tikhonov weight ε on the nullspace
    directions of a full-QP level (relative to the unit task-space curvature). ``rank_tol``:
    relative rank threshold. ``feas_tol``: inequality tolerance τ handed down the hierarchy.
    ``fast_paths``: exact closed-form / least-distance shortcuts (False: every level with
    inequalities goes through the full QP — useful to benchmark the back-ends).
    ``validate``: re-check finiteness at every solve (Tasks already check on creation).
    ``prox_steps``: at most this many proximal refinements of a full-QP level (re-solve
    with ε‖z − z_prev‖²; stops once the step is below 1e-8 relative).
    The object only caches small constant arrays; it is cheap and not thread-safe.
    """

    def __init__(
        self,
        n: int,
        *,
        solver: Union[str, QPBackend] = "daqp",
        reg: float = 1e-9,
        rank_tol: float = 1e-9,
        feas_tol: float = 1e-8,
        fast_paths: bool = True,
        validate: bool = True,
        prox_steps: int = 3,
    ):
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise ValueError(f"n must be a positive integer, got {n!r}")
        for nm, v in (("reg", reg), ("rank_tol", rank_tol), ("feas_tol", feas_tol)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{nm} must be finite and > 0, got {v!r}")
        self.n = int(n)
        self.solver_name = (
            solver if isinstance(solver, str) else getattr(solver, "__name__", "custom")
        )
        self._backend = get_backend(solver)
        self._needs_pd = getattr(self._backend, "needs_pd", True)
        # merge repeated rows before calling back-ends that may cycle forever on them
        self._dedupe = getattr(self._backend, "merge_duplicates", True)
        self.reg, self.rank_tol, self.feas_tol = float(reg), float(rank_tol), float(feas_tol)
        self.fast_paths, self.validate = bool(fast_paths), bool(validate)
        self.prox_steps = int(prox_steps)
        self._eye, self._probe = {}, {}

    @staticmethod
    def _accept(s: np.ndarray, mi: int, tol_own) -> bool:
        """Closed-form acceptance: higher rows' margins ≥ 0, own rows' ≥ −τ."""
        if s.min() >= 0.0:
            return True
        return bool(mi and (s[:mi] + tol_own).min() >= 0.0 and s[mi:].min(initial=0.0) >= 0.0)

    def _ldp(self, G: np.ndarray, h: np.ndarray):
        """min ½‖t‖² s.t. G t ≤ h (the back-end's ``ldp`` if it has one)."""
        if self._dedupe and h.shape[0] > 1:
            G, h = self._merge_duplicates(G, h)
        ldp = getattr(self._backend, "ldp", None)
        if ldp is not None:
            return ldp(G, h)
        q = G.shape[1]
        return self._backend(self._I(q), np.zeros(q), G, h)

    def _I(self, k: int) -> np.ndarray:
        E = self._eye.get(k)
        if E is None:  # shared between calls: back-ends must not modify inputs (both don't)
            E = self._eye[k] = np.eye(k)
        return E

    def _stack(self, k: int, level: Sequence[Task]):
        n = self.n
        tasks = (level,) if isinstance(level, Task) else tuple(level)
        for t in tasks:
            if not isinstance(t, Task):
                raise TypeError(f"level {k}: expected Task, got {type(t).__name__}")
            if t.A.shape[1] != n:
                raise ValueError(
                    f"task {t.name!r} (level {k}): has {t.A.shape[1]} columns, but ξ has n = {n}"
                )
        if not tasks:
            return tasks, None
        if len(tasks) == 1:
            t = tasks[0]
            return tasks, (t.A, t.b, t.C, t.d, t.sw_eq, t.sw_ineq, t.fro2, t.c_norm2, t.d_scale)
        cat = np.concatenate
        eq = [t for t in tasks if t.A.shape[0]] or [tasks[0]]
        iq = [t for t in tasks if t.C.shape[0]] or [tasks[0]]
        sa = sc = None
        if any(t.sw_eq is not None for t in tasks):
            sa = cat([np.ones(t.A.shape[0]) if t.sw_eq is None else t.sw_eq for t in eq])
            sc = cat([np.ones(t.C.shape[0]) if t.sw_ineq is None else t.sw_ineq for t in iq])
        if len(eq) == 1:
            A, b = eq[0].A, eq[0].b
        else:
            A, b = cat([t.A for t in eq]), cat([t.b for t in eq])
        if len(iq) == 1:
            t = iq[0]
            C, d, cn2, dsc = t.C, t.d, t.c_norm2, t.d_scale
        else:
            C, d = cat([t.C for t in iq]), cat([t.d for t in iq])
            cn2, dsc = cat([_c_norm2(t) for t in iq]), cat([t.d_scale for t in iq])
        return tasks, (A, b, C, d, sa, sc, sum(t.fro2 for t in eq), cn2, dsc)

    def solve(self, levels: Sequence[Union[Task, Sequence[Task]]]) -> HQPResult:
        """Solve the cascade; ``levels[0]`` has the highest priority (a level is a Task or a
        sequence of Tasks). Raises ValueError/TypeError for invalid input only; solver
        trouble is reported in the result (``ok``, ``failed_level``, ``message``)."""
        t_start = time.perf_counter()
        n, ftol, fast = self.n, self.feas_tol, self.fast_paths
        stacked = [self._stack(k, lv) for k, lv in enumerate(levels)]
        if fast:
            result = self._equality_cascade(stacked, t_start)
            if result is not None:
                return result
        rtol2 = self.rank_tol**2
        xi = np.zeros(n)
        Z = None  # None ≡ identity, else n × r with orthonormal columns
        r = n
        Gacc = np.zeros((0, n))  # higher-level rows in z: Gacc z ≤ hacc (hacc includes τ)
        hacc = tacc = cacc = _EMPTY  # ... their τ, and rank_tol²·‖C_j‖² (dead-row pruning)
        reports = []
        for k, (tasks, data) in enumerate(stacked):
            t0 = time.perf_counter()
            names = tuple(t.name for t in tasks)
            if data is None or (data[0].shape[0] == 0 and data[2].shape[0] == 0):
                reports.append(
                    LevelReport(
                        k, names, "empty", None, 0, r, _EMPTY, _EMPTY, time.perf_counter() - t0
                    )
                )
                continue
            A, b, C, d, sa, sc, fro2, cn2, dscale = data
            if cn2 is None:  # (a prebuilt Task leaves it to the general path)
                cn2 = np.einsum("ij,ij->i", C, C)
            me, mi, macc = A.shape[0], C.shape[0], hacc.shape[0]
            e = b - A @ xi  # residual of z = 0
            h = d - C @ xi if mi else _EMPTY  # margin of z = 0
            if self.validate and not math.isfinite(float(e.sum() + h.sum())):
                for t in tasks:
                    t.check_finite()
                raise ValueError(
                    f"level {k} (tasks {list(names)}): non-finite intermediate "
                    "values (inputs too large?)"
                )
            if r == 0:
                reports.append(
                    LevelReport(
                        k,
                        names,
                        "skipped",
                        None,
                        0,
                        0,
                        -e,
                        np.maximum(-h, 0.0),
                        time.perf_counter() - t0,
                        "nullspace of the higher levels is empty",
                        sa,
                        sc,
                    )
                )
                continue
            M = A if Z is None else A @ Z
            if me:
                Mw, ew = (M, e) if sa is None else (M * sa[:, None], e * sa)
                fac = LevelFactor(Mw, ew, self.rank_tol * math.sqrt(fro2))
                rank, z, N = fac.rank, fac.z, fac.N
            else:
                fac, rank, z, N = None, 0, np.zeros(r), None
            # constraint block in z: own rows on top of the higher-level rows; s = margins
            if mi:
                G = C if Z is None else C @ Z
                Gall = np.concatenate((G, Gacc)) if macc else G
                hall = np.concatenate((h, hacc)) if macc else h
            else:
                G, Gall, hall = None, Gacc, hacc
            mall = mi + macc
            s = hall - Gall @ z if mall else _EMPTY  # must end up ≥ 0 (own: ≥ −w)
            path = GN = None
            if mall == 0 or (fast and self._accept(s, mi, ftol * dscale if mi else None)):
                path = "closed-form"
            elif fast and (N is None or N.shape[1]):
                GN = Gall if N is None else Gall @ N
                t, _ = self._ldp(GN, s)
                if t is not None:
                    path = "ldp"
                    z = z + (t if N is None else N @ t)
                    s = s - GN @ t
            if path is None:
                z, msg = self._full_qp(fac, G, h, sc, Gacc, hacc, r)
                if z is None:
                    return self._fail(k, names, msg, xi, reports, t0, t_start, rank, e, h, sa, sc)
                path = "qp"
                s = hall - Gall @ z
            # ---- verify: never hand out an unchecked point
            if not math.isfinite(float(z.sum())):
                return self._fail(
                    k,
                    names,
                    f"{path} step is not finite",
                    xi,
                    reports,
                    t0,
                    t_start,
                    rank,
                    e,
                    h,
                    sa,
                    sc,
                )
            if macc and path != "closed-form" and float((s[mi:] + tacc).min()) < 0.0:
                return self._fail(
                    k,
                    names,
                    f"{path} step violates a higher-priority inequality"
                    f" by {-float(s[mi:].min()):.3g}",
                    xi,
                    reports,
                    t0,
                    t_start,
                    rank,
                    e,
                    h,
                    sa,
                    sc,
                )
            w = np.maximum(-s[:mi], 0.0) if mi else _EMPTY  # = max(0, C ξ*_k − d)
            xi = xi + (z if Z is None else Z @ z)
            ea = M @ z - e  # = A ξ*_k − b
            if k + 1 < len(stacked):
                # hand the rows down: C_j ξ ≤ d_j + w*_j + τ_j, margin s = that bound − C_j ξ*_k
                if mi:
                    tol_own = ftol * dscale
                    s_own = s[:mi] + w + tol_own
                    # (only on the QP path and well above τ: elsewhere w is round-off)
                    keep = w <= 10.0 * tol_own if path == "qp" else None
                    if keep is not None and not keep.all():
                        GN = None
                        # a row with w*_i > 0 is an equality on the whole optimal set of this
                        # level (C_i ξ − d_i = w*_i, else the slack could shrink): remove its
                        # direction from the nullspace instead of keeping a degenerate row
                        Gv = G[~keep] if N is None else G[~keep] @ N
                        if Gv.shape[1]:
                            Nv = LevelFactor(
                                Gv,
                                np.zeros(Gv.shape[0]),
                                self.rank_tol * math.sqrt(float(cn2[~keep].sum())),
                            ).N
                            if Nv is not None:
                                N = Nv if N is None else N @ Nv
                        G, s_own, tol_own, cn2 = G[keep], s_own[keep], tol_own[keep], cn2[keep]
                    Gacc = np.concatenate((G, Gacc)) if macc else G
                    hacc = np.concatenate((s_own, s[mi:])) if macc else s_own
                    tacc = np.concatenate((tol_own, tacc)) if macc else tol_own
                    cacc = np.concatenate((rtol2 * cn2, cacc)) if macc else rtol2 * cn2
                elif macc:
                    hacc = s
                if hacc.shape[0]:
                    # rows the step made active keep a margin ≥ τ_j: z = 0 must stay strictly
                    # feasible for the next level despite round-off (drift ≤ τ_j per level)
                    hacc = np.maximum(hacc, tacc)
                if N is not None:
                    Z = N if Z is None else Z @ N
                    r = N.shape[1]
                    if hacc.shape[0]:
                        # (the LDP already formed Gall·N unless rows were converted since)
                        Gacc = GN if GN is not None else Gacc @ N
                        live = np.einsum("ij,ij->i", Gacc, Gacc) > cacc
                        if not live.all():  # rows no lower level can move any more
                            Gacc, hacc, tacc, cacc = (
                                Gacc[live],
                                hacc[live],
                                tacc[live],
                                cacc[live],
                            )
                    else:
                        Gacc = np.zeros((0, r))
            reports.append(
                LevelReport(
                    k,
                    names,
                    "optimal",
                    path,
                    rank,
                    r if N is None else N.shape[1],
                    ea,
                    w,
                    time.perf_counter() - t0,
                    "",
                    sa,
                    sc,
                )
            )
        return HQPResult(xi, True, tuple(reports), None, "ok", time.perf_counter() - t_start)


def solve(
    levels: Sequence[Sequence[Task]],
    n: int,
    *,
    solver: Union[str, QPBackend] = "daqp",
    reg: float = 1e-9,
    rank_tol: float = 1e-9,
    feas_tol: float = 1e-8,
    fast_paths: bool = True,
    validate: bool = True,
    prox_steps: int = 3,
) -> HQPResult:
    """One-shot wrapper around :class:`HierarchicalQP` (same parameters)."""
    return HierarchicalQP(
        n,
        solver=solver,
        reg=reg,
        rank_tol=rank_tol,
        feas_tol=feas_tol,
        fast_paths=fast_paths,
        validate=validate,
        prox_steps=prox_steps,
    ).solve(levels)
