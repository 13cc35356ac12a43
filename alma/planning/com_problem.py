"""QP/SQP transcription of the COM planning problem (see :mod:`alma.planning.com_planner`).

Condensed per-axis variables. The knot states ``q_k = (p, v, a)_k`` (k = 0..K) of *one* axis are
``q_k = L_k y_ax + q0_k``: ``L`` (K+1, 3, n) is the same map for every axis (one column per free
knot state, ballistic propagation across flight segments) and the offsets ``q0`` (K+1, 3, 3 axes)
hold what is fixed: the measured knot 0, the gravity acceleration a_b = (0, 0, -g) around flight,
the prescribed z of ``height_mode="fixed"``. Variables ``y = (y_x, y_y[, y_z])`` (z only in the
free-height mode), positions relative to ``origin`` = (COM x, COM y, ground height). A segment is
the quintic Hermite interpolant of its two knot states, so at a sample (segment, s) every axis
reads ``p_ax = M_p y_ax + p0_ax`` with one row ``M_p`` (n,) shared by the axes, and the cost is
separable: ``H = blockdiag(H_xy, H_xy[, H_z])``.

:class:`~alma.planning.com_structure.ComStructure` holds everything that depends only on the segment durations ``T_k`` and the
flight pattern (sample and quadrature maps, Hessian, Jacobi scaling, bound rows); the planner
caches it by the rounded durations, so the re-plans of a periodic gait reuse it. What depends on
the measured state, the polygons and the command (offsets, ZMP rows, linear cost) is a handful of
matrix products per re-plan (:class:`ComProblem`).
"""

from __future__ import annotations

import time

import numpy as np

from alma.control.qp_backends import BACKENDS, solve_daqp_pd, solve_quadprog
from alma.planning.com_geometry import hull_halfplanes
from alma.planning.com_spline import QuinticSpline, hermite_coefficients
from alma.planning.com_structure import ComStructure, _cat
from alma.planning.support_polygon import centroid

QP_FEAS_TOL = 1e-6  # accepted primal infeasibility of a QP answer (constraints in metres)


def solve_qp(H, f, A, b, solver: str):
    """min 1/2 x'Hx + f'x s.t. A x <= b -> (x or None, message), on the WBC's back-ends
    (`alma.control.qp_backends`: quadprog, or DAQP for H ≻ 0). Never raises for numerics;
    the answer's feasibility is checked here again."""
    H, f = np.ascontiguousarray(H, dtype=float), np.ascontiguousarray(f, dtype=float)
    A, b = np.ascontiguousarray(A, dtype=float), np.ascontiguousarray(b, dtype=float)
    if solver not in BACKENDS:
        return None, f"unknown solver {solver!r}"
    if not len(b):  # unconstrained: one inactive row for the back-ends
        A, b = np.zeros((1, len(f))), np.ones(1)
    try:
        x, err = (solve_daqp_pd if solver == "daqp" else solve_quadprog)(H, f, A, b)
    except ValueError as exc:  # a back-end raising for its numerics is a failed solve
        return None, f"{solver}: {exc}"
    if x is None:
        return None, err
    x = np.asarray(x, dtype=float)
    if x.shape != f.shape or not np.all(np.isfinite(x)):
        return None, f"{solver}: non-finite solution"
    viol = float(np.max(A @ x - b, initial=0.0))
    if viol > QP_FEAS_TOL:
        return None, f"{solver}: solution violates its constraints by {viol:.2e}"
    return x, f"{solver}: optimal"


class ComProblem:
    """One planning instance: offsets, ZMP rows, linear cost and the SQP (see module doc)."""

    def __init__(
        self,
        params,
        t_now,
        state,
        segments,
        v_des,
        h_rel,
        ground_height,
        structure: ComStructure | None = None,
    ):
        self.params, self.t_now, self.segments = params, t_now, segments
        self.g = float(params.gravity)
        self.ab = np.array([0.0, 0.0, -self.g])
        p0, v0, a0 = state
        self.origin = np.array([p0[0], p0[1], ground_height])
        self.h_rel = h_rel
        self.T = np.array([s.t_end - s.t_start for s in segments])
        self.knot_t = np.array([segments[0].t_start] + [s.t_end for s in segments])
        self.flight = np.array([s.is_flight for s in segments])
        self.v_des = v_des if callable(v_des) else (lambda t, v=np.asarray(v_des, float): v)
        self._vd_const = None if callable(v_des) else np.asarray(v_des, float).reshape(2)
        fixed_z = params.height_mode == "fixed"
        self.st = st = structure or ComStructure(params, self.T, self.flight, fixed_z)
        self.n, self.ny, self.D = st.n, st.ny, st.D
        self.nonlinear = not fixed_z and st.n > 0
        self.sample_times = self.knot_t[st.seg] + st.s * self.T[st.seg]
        self.S = st.S
        self._viol = None
        self.qp_time = 0.0  # [s] spent in the QP solver (all iterations, slack QPs included)
        self._offsets(p0 - self.origin, v0, a0)
        self._zmp_rows()
        self._bound_rows()
        self._linear_cost()

    @property
    def H(self) -> np.ndarray:
        """Cost Hessian (unscaled): the cost is 1/2 y'Hy + f'y + const."""
        return self.st.Hs / np.outer(self.D, self.D)

    @property
    def n_rows(self) -> int:
        """Constraint rows depending on the variables: ZMP, z bounds (free height), terminal."""
        return len(self.rs) + len(self.b_B)

    @property
    def var_info(self) -> np.ndarray:
        """(ny, 3): (knot, axis, derivative) of every variable."""
        kd = self.st.kd
        return np.vstack(
            [
                np.column_stack([kd[:, 0], np.full(len(kd), ax), kd[:, 1]])
                for ax in range(self.st.n_axes)
            ]
        )

    # -- what the measured state fixes ---------------------------------------------------------
    def _offsets(self, p0, v0, a0):
        """Knot offsets q0 (measured knot 0, a_b around flight, ballistic flight, prescribed z)
        and the offsets they give at the samples (p0, a0) and quadrature points (p0, v0, a0)."""
        st, T, ab = self.st, self.T, self.ab
        K0 = np.zeros((len(T) + 1, 3, 3))  # (knot, derivative, axis)
        K0[0, 0], K0[0, 1] = p0, v0
        K0[0, 2] = ab if self.flight[0] else a0
        K0[1:, 2][np.append(self.flight[1:], False) & ~self.flight] = ab  # lift-off knots
        K0[st.free, : st.n_axes] = 0.0
        for k in np.flatnonzero(self.flight):  # ballistic propagation
            K0[k + 1, 0] = K0[k, 0] + T[k] * K0[k, 1] + 0.5 * T[k] ** 2 * ab
            K0[k + 1, 1] = K0[k, 1] + T[k] * ab
            K0[k + 1, 2] = ab
        if st.fixed_z:
            vec = np.array([p0[2], v0[2], a0[2], self.h_rel, 0.0, 0.0])
            K0[:, :, 2] = st.Wz @ vec
            K0[0, :, 2] = (p0[2], v0[2], a0[2])
        self.K0, K0c = K0, _cat(K0)
        self.Po = np.einsum("si,sia->sa", st.Wp, K0c[st.seg])
        self.Ao = np.einsum("si,sia->sa", st.Wa, K0c[st.seg])
        Kq = K0c[st.segq]
        self.qo = [np.einsum("qi,qia->qa", w, Kq) for w in st.Wq]  # p, v, a offsets (Nq, 3)

    def _zmp_rows(self):
        """Half-planes (rn, rh) of each sample's polygon, relative to the origin; rs: sample."""
        st = self.st
        polys = [self.segments[k].polygon for k in st.stance]
        m = np.array([len(p.h) for p in polys], dtype=int)
        Gc = np.concatenate([p.G for p in polys]) if polys else np.zeros((0, 2))
        hc = np.concatenate([p.h for p in polys]) if polys else np.zeros(0)
        per = m[st.sample_stance]  # rows per sample
        self.rs = rs = np.repeat(np.arange(st.S), per)
        self.row_start = np.cumsum(per) - per
        gi = (np.cumsum(m) - m)[st.sample_stance[rs]] + np.arange(len(rs)) - self.row_start[rs]
        self.rn = Gc[gi]
        self.rh = hc[gi] - self.rn @ self.origin[:2]

    def _bound_rows(self):
        """Contact force f_min <= F/g <= max, height |z - h_nom| <= band (z block), and the
        terminal DCM p_xy + v_xy / omega (omega = sqrt(g / h_nom)) inside the hull of the stance
        vertices of the last ``terminal_window`` seconds (a fall is then infeasible, flagged)."""
        P, st, g = self.params, self.st, self.g
        Fo = (self.Ao[:, 2] + g) / g
        Pz = self.Po[:, 2]
        b = np.concatenate(
            [
                Fo - st.f_min,
                P.max_normal_acceleration - Fo,
                self.h_rel + P.height_band - Pz,
                Pz - (self.h_rel - P.height_band),
            ]
        )
        # rows of the QPs: B y <= b_B, sample bs; the fixed-height force / height rows do not
        # depend on y (z, F prescribed): constants b_const (row residual -b_const), only checked
        if st.fixed_z:
            self.b_const, self.B, self.b_B = b, np.zeros((0, st.ny)), np.zeros(0)
            self.bs = np.zeros(0, dtype=int)
        else:  # the z block: -M_a / g, M_a / g, M_p, -M_p
            self.b_const, self.B, self.b_B = np.zeros(0), np.zeros((4 * st.S, st.ny)), b
            self.B[:, 2 * st.n :] = np.vstack([-st.Ma / g, st.Ma / g, st.Mp, -st.Mp])
            self.bs = np.tile(np.arange(st.S), 4)
        if not (P.terminal_dcm and st.S):
            return
        k = int(st.seg[-1])
        t_k = self.segments[k].t_end
        pts = np.vstack(
            [
                s.polygon.vertices
                for s in self.segments
                if not s.is_flight and s.t_end > t_k - P.terminal_window
            ]
        )
        G, h = hull_halfplanes(pts)
        om = np.sqrt(g / max(self.h_rel, 1e-3))
        lin = st.L[k + 1, 0] + st.L[k + 1, 1] / om  # (n,), same for x and y
        off = self.K0[k + 1, 0, :2] + self.K0[k + 1, 1, :2] / om
        rows = np.zeros((len(h), st.ny))
        rows[:, : st.n] = G[:, :1] * lin
        rows[:, st.n : 2 * st.n] = G[:, 1:] * lin
        self.B = np.vstack([self.B, rows])
        self.b_B = np.concatenate([self.b_B, h - G @ (off + self.origin[:2])])
        self.bs = np.concatenate([self.bs, np.full(len(h), st.S - 1)])

    def _linear_cost(self):
        P, st = self.params, self.st
        (pq, vq, aq) = self.qo
        if self._vd_const is not None:
            vd = self._vd_const
        else:
            tq = self.t_now + st.tq_rel
            vd = np.array([np.asarray(self.v_des(t), dtype=float).reshape(2) for t in tq])
        fxy = st.Ea @ aq[:, :2] + st.Ev @ (vq[:, :2] - vd)
        if P.w_centroid > 0.0 and len(st.stance):
            cen = np.zeros((len(self.segments), 2))
            for k in st.stance:
                cen[k] = centroid(self.segments[k].polygon.vertices) - self.origin[:2]
            fxy = fxy + st.Ec @ (pq[:, :2] - cen[st.segq])
        parts = [fxy[:, 0], fxy[:, 1]]
        if not st.fixed_z:
            parts.append(st.Eaz @ aq[:, 2] + st.Eh @ (pq[:, 2] - self.h_rel))
        self.f = np.concatenate(parts)

    # -- constraints ---------------------------------------------------------------------------
    def _Y(self, y):
        return np.asarray(y, dtype=float).reshape(self.st.n_axes, self.st.n).T

    def _zmp_terms(self, y):
        st, rs, rn = self.st, self.rs, self.rn
        Y = self._Y(y)
        p, a = self.Po.copy(), self.Ao.copy()
        p[:, : st.n_axes] += st.Mp @ Y
        a[:, : st.n_axes] += st.Ma @ Y
        F = a[:, 2] + self.g
        npx = np.einsum("rc,rc->r", rn, p[rs, :2]) - self.rh
        nax = np.einsum("rc,rc->r", rn, a[rs, :2])
        return p, a, F, npx, nax, F[rs] * npx - p[rs, 2] * nax

    def constraints(self, y):
        """The QP's constraint rows linearised at y: (C, c) with C y <= c (ZMP rows, then the
        bound rows depending on y, ``B``).

        ``f = F (G p_xy - h) - p_z G a_xy``; its gradient has the x / y blocks
        ``G_x,y (F M_p - p_z M_a)`` and (free height) the z block
        ``(G p_xy - h) M_a - (G a_xy) M_p``.
        """
        st, rs, rn = self.st, self.rs, self.rn
        p, a, F, npx, nax, f = self._zmp_terms(y)
        Q = (F[:, None] * st.Mp - p[:, 2:3] * st.Ma)[rs]
        blocks = [rn[:, :1] * Q, rn[:, 1:] * Q]
        if not st.fixed_z:
            blocks.append(npx[:, None] * st.Ma[rs] - nax[:, None] * st.Mp[rs])
        grad = np.hstack(blocks)
        return (
            np.vstack([grad / self.g, self.B]),
            np.concatenate([(grad @ y - f) / self.g, self.b_B]),
        )

    def _row_residuals(self, y):
        """ZMP rows f / g; bound rows in sample order: 4 S force / height rows, terminal rows."""
        return (
            self._zmp_terms(y)[-1] / self.g,
            np.concatenate([-self.b_const, self.B @ y - self.b_B]),
        )

    def _per_sample(self, fz, fb):
        """Max over each sample's ZMP rows (S,) and bound rows (S,)."""
        S = self.S
        vz = np.maximum.reduceat(fz, self.row_start) if S else np.zeros(0)
        vb = fb[: 4 * S].reshape(4, S).max(axis=0) if S else np.zeros(0)
        if len(fb) > 4 * S:
            vb[-1] = max(vb[-1], fb[4 * S :].max())
        return vz, vb

    def sample_violations(self, y):
        """Per-sample exact violation (S,) >= 0: max over its ZMP and bound rows [m]."""
        vz, vb = self._per_sample(*self._row_residuals(y))
        return np.maximum(np.maximum(vz, vb), 0.0)

    def violations(self, y) -> tuple[float, float, float]:
        """Max violations at the samples, >= 0 [m]: (ZMP rows, bound rows, rows at t_now).

        The first two leave out the sample at t_now when it is fixed by the measured state
        (nothing the plan can change); the third is that sample alone (0 if not fixed).
        """
        if self._viol is not None and self._viol[0] is y:
            return self._viol[1]
        vz, vb = self._per_sample(*self._row_residuals(y))
        live, fixed = ~self.st.fixed0, self.st.fixed0
        out = (
            float(np.max(vz[live], initial=0.0)),
            float(np.max(vb[live], initial=0.0)),
            float(max(np.max(vz[fixed], initial=0.0), np.max(vb[fixed], initial=0.0))),
        )
        self._viol = (y, out)  # the SQP's last iterate is asked again by the planner
        return out

    def solve_qp_at(self, y):
        """QP linearised at y: hard constraints first, per-sample slacks if infeasible.

        Rows not depending on y (fixed by the measured state) are left out: their violation
        cannot be changed and is only reported. -> (y_new or None, message, softened).
        """
        P, D, ny = self.params, self.D, self.ny
        C, c = self.constraints(y)
        C = C * D
        live = np.max(np.abs(C), axis=1, initial=0.0) > 1e-12
        C, c = C[live], c[live]
        rows = np.concatenate([self.rs, self.bs])[live]
        f = self.f * D
        t0 = time.perf_counter()
        x, msg = solve_qp(self.st.Hs, f, C, c, P.solver)
        self.qp_time += time.perf_counter() - t0
        if x is not None:
            return D * x, msg, False
        # infeasible: one slack per sample, f_r <= s_j, cost slack_weight s_j^2 (s_j >= 0 is
        # implied: a negative slack only tightens). Slacks scaled to a unit Hessian diagonal.
        S, ds = self.S, 1.0 / np.sqrt(2.0 * P.slack_weight)
        E = np.zeros((len(rows), S))
        E[np.arange(len(rows)), rows] = ds
        Hs = np.eye(ny + S)
        Hs[:ny, :ny] = self.st.Hs
        fs = np.concatenate([f, np.zeros(S)])
        t0 = time.perf_counter()
        xs, msg_s = solve_qp(Hs, fs, np.hstack([C, -E]), c, P.solver)
        self.qp_time += time.perf_counter() - t0
        if xs is None:
            return None, f"{msg}; with slacks: {msg_s}", True
        return D * xs[:ny], f"{msg_s} (constraints softened)", True

    def merit(self, y) -> float:
        """Cost + merit_weight * sum_j v_j + slack_weight * sum_j v_j^2 (exact violations);
        the cost 1/2 y'Hy + f'y up to a constant."""
        P = self.params
        v = self.sample_violations(y)
        x = y / self.D
        return float(
            0.5 * x @ self.st.Hs @ x
            + self.f @ y
            + P.merit_weight * v.sum()
            + P.slack_weight * v @ v
        )

    def sqp(self, y, n_iter, n_max=None):
        """Up to ``n_iter`` iterations, continued up to ``n_max`` while the violation exceeds
        ``feasibility_tol`` and still drops (by more than ``1 - sqp_stall_ratio`` per
        iteration: a minimum-violation plan is not refined forever). -> (y or None if the
        first QP failed, QPs solved, violation history, messages)."""
        P = self.params
        msgs, hist, y_ok, iters = [], [], None, 0
        if self.ny == 0:
            return np.zeros(0), 0, [max(self.violations(y)[:2])], ["no free variables"]
        n_max = max(n_iter, n_max or n_iter, 1)
        for it in range(n_max):
            y_new, msg, soft = self.solve_qp_at(y)
            msgs.append(msg)
            if y_new is None:
                break
            stop = not self.nonlinear
            if self.nonlinear and P.line_search and y_ok is not None:
                phi0, d, alpha = self.merit(y), y_new - y, 1.0
                while self.merit(y + alpha * d) > phi0 + 1e-12 * (1.0 + abs(phi0)):
                    alpha *= 0.5
                    if alpha < 1e-2:
                        alpha, stop = 0.0, True  # no descent: keep the current iterate
                        break
                y_new = y + alpha * d
            step = float(np.max(np.abs(y_new - y), initial=0.0))
            y = y_ok = y_new
            iters += 1
            hist.append(max(self.violations(y)[:2]))
            stalled = len(hist) >= 2 and hist[-1] > max(
                P.sqp_stall_ratio * hist[-2], P.feasibility_tol
            )
            if (
                stop
                or stalled
                or step < P.step_tol
                or (it + 1 >= n_iter and hist[-1] <= P.feasibility_tol)
            ):
                break
        return y_ok, iters, hist, msgs

    # -- linearisation points and the result ---------------------------------------------------
    def warm_start(self, prev) -> np.ndarray:
        """Linearisation point: the previous plan at the new knots; beyond its end, x-y moving
        on at its final velocity, z at the nominal height, zero acceleration."""
        st = prev.spline.states(self.knot_t)  # (nk, axis, derivative)
        dt = self.knot_t - prev.end_time
        late = dt > 0.0
        if np.any(late):
            pe, ve = st[-1, :, 0].copy(), st[-1, :, 1].copy()  # clamped: the end state
            st[late, :2, 0] = pe[:2] + dt[late, None] * ve[:2]
            st[late, :2, 1] = ve[:2]
            st[late, 2, :] = (self.h_rel + self.origin[2], 0.0, 0.0)
            st[late, :, 2] = 0.0
        k, d = self.st.kd.T
        na = self.st.n_axes
        Y = st[k, :na, d] - np.where(d == 0, 1.0, 0.0)[:, None] * self.origin[:na]
        return Y.T.ravel()

    def cold_start(self) -> np.ndarray:
        """Guess: x-y moving at v_des(t_now) from the measured position, z at the nominal."""
        vd = np.asarray(self.v_des(self.t_now), dtype=float).reshape(2)
        k, d = self.st.kd.T
        dt = self.knot_t[k] - self.t_now
        cols = [np.where(d == 0, vd[ax] * dt, np.where(d == 1, vd[ax], 0.0)) for ax in range(2)]
        if not self.st.fixed_z:
            cols.append(np.where(d == 0, self.h_rel, 0.0))
        return np.concatenate(cols)

    def knot_states(self, y) -> np.ndarray:
        """(nk, axis, derivative) absolute knot states of the plan y."""
        knots = self.K0.copy()
        knots[:, :, : self.st.n_axes] += self.st.L @ self._Y(y)
        knots[:, 0, :] += self.origin
        return knots.transpose(0, 2, 1)

    def spline(self, y) -> QuinticSpline:
        return QuinticSpline(self.knot_t, hermite_coefficients(self.knot_states(y), self.T))
