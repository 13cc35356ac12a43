"""The paths a level of the hierarchical QP (`hqp.HierarchicalQP`) is solved by, besides the
closed form and the least-distance QP of `solve`: the exact equality cascade (the controller's
common case), the full QP of a level in task-space coordinates (v, t, w) with its proximal
refinement, the merging of duplicated inequality rows, and the failure report. The maths and
the tolerances are the module docstring of `hqp`."""

from __future__ import annotations

import math
import time
from typing import Optional

import numpy as np

from alma.control.hqp_factor import LevelFactor
from alma.control.hqp_task import HQPResult, LevelReport, Task

_EMPTY = np.zeros(0)


def _c_norm2(t: Task) -> np.ndarray:
    return t.c_norm2 if t.c_norm2 is not None else np.einsum("ij,ij->i", t.C, t.C)


class LevelPaths:
    """The level paths of `HierarchicalQP` (a mixin: they use its tolerances and sizes)."""

    def _equality_cascade(self, stacked, t_start) -> Optional[HQPResult]:
        """Fast path (exact): the cascade of the equality parts alone, accepted when its ξ*
        satisfies every level's inequalities (own rows within τ, as the closed form below).

        The equality-only cascade minimises each level's residual over a superset of the
        full problem's optimal set of the levels above; if its point is feasible for all
        inequalities (zero slacks, the least possible), it attains every level's minimum of
        the full problem, so it is lexicographically optimal. None: not accepted (or not
        finite) — the general cascade decides. One factorisation per level and no
        hand-down bookkeeping: this is the controller's common case.
        """
        n = self.n
        xi = np.zeros(n)
        Z, r = None, n  # None ≡ identity
        ranks, dims, times = [], [], [t_start]
        last = max(
            (k for k, (_, data) in enumerate(stacked) if data is not None and data[0].shape[0]),
            default=-1,
        )
        for k, (_tasks, data) in enumerate(stacked):
            rank = 0
            if data is not None and data[0].shape[0] and r:
                A, b, _, _, sa, _, fro2, _, _ = data
                e = b - A @ xi
                M = A if Z is None else A @ Z
                if sa is not None:
                    M, e = M * sa[:, None], e * sa
                fac = LevelFactor(M, e, self.rank_tol * math.sqrt(fro2), nullspace=k < last)
                rank = fac.rank
                if rank:
                    xi = xi + (fac.z if Z is None else Z @ fac.z)
                    N = fac.N
                    if N is None:  # (the last level: no basis needed)
                        r -= rank
                    else:
                        Z = N if Z is None else Z @ N
                        r = N.shape[1]
            ranks.append(rank)
            dims.append(r)
            times.append(time.perf_counter())
        if not math.isfinite(float(xi.sum())):
            return None
        slacks = []
        for _tasks, data in stacked:
            if data is None or data[2].shape[0] == 0:
                slacks.append(_EMPTY)
                continue
            v = data[2] @ xi - data[3]
            # every inequality at ξ*: C ξ* − d ≤ τ = feas_tol (1 + |d|)
            if float((v - self.feas_tol * data[8]).max()) > 0.0:
                return None
            slacks.append(v)
        reports = []
        r = n
        for k, (tasks, data) in enumerate(stacked):
            dt = times[k + 1] - times[k]  # this level's factorisation (the final check is shared)
            names = tuple(t.name for t in tasks)
            if data is None or (data[0].shape[0] == 0 and data[2].shape[0] == 0):
                reports.append(LevelReport(k, names, "empty", None, 0, r, _EMPTY, _EMPTY, dt))
                continue
            A, b, sa, sc = data[0], data[1], data[4], data[5]
            ea = A @ xi - b
            w = np.maximum(slacks[k], 0.0) if slacks[k].shape[0] else _EMPTY
            if r == 0:
                reports.append(
                    LevelReport(
                        k,
                        names,
                        "skipped",
                        None,
                        0,
                        0,
                        ea,
                        w,
                        dt,
                        "nullspace of the higher levels is empty",
                        sa,
                        sc,
                    )
                )
                continue
            r = dims[k]
            reports.append(
                LevelReport(k, names, "optimal", "closed-form", ranks[k], r, ea, w, dt, "", sa, sc)
            )
        return HQPResult(xi, True, tuple(reports), None, "ok", time.perf_counter() - t_start)

    def _full_qp(self, fac, G, h, sc, Gacc, hacc, r):
        """The level QP in task-space coordinates z = T v + N t (see :class:`LevelFactor`):

            min ½‖v − c‖² + ½‖w‖² + ½ε‖t‖²  s.t.  Gs(Tv + Nt) − w ≤ hs,  Gacc(Tv + Nt) ≤ hacc

        H = diag(1, ε, 1) is perfectly scaled whatever the conditioning of A_k Z (that moves
        into the constraint rows, which active-set solvers handle); ε only touches the
        nullspace directions t and its bias is removed by proximal refinement.
        """
        macc = Gacc.shape[0]
        mi = 0 if G is None else G.shape[0]
        if macc > 1 and self._dedupe:
            Gacc, hacc = self._merge_duplicates(Gacc, hacc)
            macc = Gacc.shape[0]
        if mi > 1 and self._dedupe:
            G, h, sc = self._merge_duplicates(G, h, sc)
            mi = G.shape[0]
        rank = 0 if fac is None else fac.rank
        N = None if fac is None else fac.N
        Tm = fac.T() if rank else None
        q = r if N is None else N.shape[1]
        backend = self._backend
        if q == 0:
            eps = 0.0  # H = I: well conditioned
            backend = getattr(backend, "pd", backend)
        else:  # back-ends accepting a singular H (DAQP's proximal mode) get ε = 0
            eps = self.reg if self._needs_pd else 0.0
        nv = rank + q + mi
        diag = np.ones(nv)
        diag[rank : rank + q] = eps
        H = np.diag(diag)
        f = np.zeros(nv)
        if rank:
            f[:rank] = -fac.c

        def cols(X):  # X (rows × r) in z  →  rows × (rank + q) in (v, t)
            XN = X if N is None else X @ N
            return np.hstack((X @ Tm, XN)) if rank else XN

        Gq = np.zeros((mi + macc, nv))
        if mi:
            Gs, hs = (G, h) if sc is None else (G * sc[:, None], h * sc)
            Gq[:mi, : rank + q] = cols(Gs)
            Gq[:mi, rank + q :] = -self._I(mi)
        if macc:
            Gq[mi:, : rank + q] = cols(Gacc)
        hq = (np.concatenate((hs, hacc)) if macc else hs) if mi else hacc
        if Gq.shape[0] == 0:  # (not reached: no constraints ⇒ closed form)
            x = -f / np.where(diag > 0, diag, 1.0)
        else:
            x, msg = backend(H, f, Gq, hq)
            if x is None:
                return None, msg or "QP back-end failed"
            f0 = f
            for _ in range(self.prox_steps if eps else 0):  # ε‖t − t_prev‖², same H
                f = f0.copy()
                f[rank : rank + q] -= eps * x[rank : rank + q]
                x2, _ = backend(H, f, Gq, hq)
                if x2 is None:  # keep the (valid, slightly biased) previous solution
                    break
                step = float(np.abs(x2[rank : rank + q] - x[rank : rank + q]).max())
                x = x2
                if step <= 1e-8 * (1.0 + float(np.abs(x[rank : rank + q]).max())):
                    break
        t = x[rank : rank + q]
        z = t if N is None else N @ t
        if rank:
            z = z + Tm @ x[:rank]
        return z, None

    def _merge_duplicates(self, G, h, sc=False):
        """Merge exactly repeated rows (active-set solvers can cycle on them — quadprog then
        never returns). Higher rows (sc is False): keep the tightest bound of equal rows.
        Own rows: equal (g, h) rows carry Σω max(0, g z − h)², i.e. one row with weight Σω."""
        m, r = G.shape
        rv = self._probe.get(r)
        if rv is None:
            rv = self._probe[r] = np.random.default_rng(r).standard_normal(r + 1)
        key = G @ rv[:r]
        if sc is not False:
            key = key + rv[r] * h
        ks = np.sort(key)
        if not (ks[1:] == ks[:-1]).any():  # (cheap common case: no repeated rows)
            return (G, h) if sc is False else (G, h, sc)
        uniq, first, inv = np.unique(key, return_index=True, return_inverse=True)
        if sc is False:
            hmin = np.full(uniq.shape[0], np.inf)
            np.minimum.at(hmin, inv, h)
            return G[first], hmin
        w = np.bincount(inv, weights=np.ones(m) if sc is None else sc * sc)
        return G[first], h[first], np.sqrt(w)

    def _fail(self, k, names, msg, xi, reports, t0, t_start, rank, e, h, sa, sc):
        # the failed level's residual / slacks are those of the returned ξ (levels above)
        reports.append(
            LevelReport(
                k,
                names,
                "failed",
                None,
                rank,
                0,
                -e,
                np.maximum(-h, 0.0),
                time.perf_counter() - t0,
                msg,
                sa,
                sc,
            )
        )
        above = f"levels 0..{k - 1}" if k else "no level (ξ = 0)"
        message = (
            f"level {k} (tasks: {', '.join(repr(s) for s in names)}) failed with "
            f"solver {self.solver_name!r}: {msg}; returning the solution of {above}"
        )
        return HQPResult(xi, False, tuple(reports), k, message, time.perf_counter() - t_start)
