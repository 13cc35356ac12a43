"""QP/SQP transcription of the COM planning problem (see :mod:`alma.planning.com_planner`).

Variables ``y``: the free knot states (p, v, a per axis; positions relative to ``origin`` = (COM
x, COM y, ground height)), then one slack ``s_j`` per constraint sample. Every knot state is an
affine function ``Ks[k, axis, d] @ y + K0[k, axis, d]`` (d = 0, 1, 2: p, v, a) of ``y``: fixed
(measured knot 0, ballistic flight knots, prescribed z) or one variable. Every quantity sampled
inside a segment is then affine in ``y`` through the quintic Hermite weights.
"""

from __future__ import annotations

import numpy as np

from alma.planning.com_spline import QuinticSpline, gauss_legendre01, hermite_coefficients, \
    hermite_weights
from alma.planning.support_polygon import centroid, support_polygon

QP_FEAS_TOL = 1e-6  # accepted primal infeasibility of a QP answer (constraints in metres)
_DAQP_INF = 1e30


def solve_qp(H, f, A, b, solver: str):
    """min 1/2 x'Hx + f'x s.t. A x <= b -> (x or None, message). Never raises for numerics."""
    H, f = np.ascontiguousarray(H, dtype=float), np.ascontiguousarray(f, dtype=float)
    A, b = np.ascontiguousarray(A, dtype=float), np.ascontiguousarray(b, dtype=float)
    try:
        if solver == "quadprog":
            import quadprog

            x = (quadprog.solve_qp(H, -f, -A.T, -b, 0) if len(b) else quadprog.solve_qp(H, -f))[0]
        elif solver == "daqp":
            import daqp

            # daqp reads raw buffers: every array must be C-contiguous float64 / intc
            x, _, flag, _ = daqp.solve(H, f, A, b, np.full(len(b), -_DAQP_INF),
                                       np.zeros(len(b), dtype=np.intc), primal_tol=1e-9)
            if flag != 1:
                return None, f"daqp: exit flag {flag}"
        else:
            return None, f"unknown solver {solver!r}"
    except ValueError as exc:  # quadprog: "constraints are inconsistent", "G not PD"
        return None, f"{solver}: {exc}"
    x = np.asarray(x, dtype=float)
    if x.shape != f.shape or not np.all(np.isfinite(x)):
        return None, f"{solver}: non-finite solution"
    viol = float(np.max(A @ x - b, initial=0.0))
    if viol > QP_FEAS_TOL:
        return None, f"{solver}: solution violates its constraints by {viol:.2e}"
    return x, f"{solver}: optimal"


class ComProblem:
    """One planning instance: parameterisation, cost, (linearised) constraints and the SQP."""

    def __init__(self, params, t_now, state, segments, v_des, h_rel, ground_height):
        self.params, self.t_now, self.segments = params, t_now, segments
        self.g = g = float(params.gravity)
        self.ab = np.array([0.0, 0.0, -g])
        p0, v0, a0 = state
        self.origin = np.array([p0[0], p0[1], ground_height])
        self.h_rel = h_rel
        self.T = np.array([s.t_end - s.t_start for s in segments])
        self.knot_t = np.array([segments[0].t_start] + [s.t_end for s in segments])
        self.flight = np.array([s.is_flight for s in segments])
        self.v_des = v_des if callable(v_des) else (lambda t, v=np.asarray(v_des, float): v)
        self._parameterise(p0 - self.origin, v0, a0)
        self._build_samples()
        self._build_cost()

    # -- knot states as affine functions of y --------------------------------------------------
    def _parameterise(self, p0, v0, a0):
        P = self.params
        nseg, nk = len(self.segments), len(self.segments) + 1
        fixed_z = P.height_mode == "fixed"
        zprof = self._z_profile(p0[2], v0[2], a0[2]) if fixed_z else None
        Ks = np.zeros((nk, 3, 3, 9 * nk))
        K0 = np.zeros((nk, 3, 3))
        info: list[tuple[int, int, int]] = []

        def var(k, ax, d):
            Ks[k, ax, d, len(info)] = 1.0
            info.append((k, ax, d))

        K0[0, :, 0], K0[0, :, 1] = p0, v0
        for ax in range(3):
            if self.flight[0]:
                K0[0, ax, 2] = self.ab[ax]
            elif P.constrain_initial_acceleration or (fixed_z and ax == 2):
                K0[0, ax, 2] = a0[ax]
            else:
                var(0, ax, 2)
        for k in range(nseg):
            T = self.T[k]
            if self.flight[k]:  # ballistic propagation, no new variables
                Ks[k + 1, :, 0] = Ks[k, :, 0] + T * Ks[k, :, 1]
                K0[k + 1, :, 0] = K0[k, :, 0] + T * K0[k, :, 1] + 0.5 * T * T * self.ab
                Ks[k + 1, :, 1] = Ks[k, :, 1]
                K0[k + 1, :, 1] = K0[k, :, 1] + T * self.ab
                K0[k + 1, :, 2] = self.ab
                continue
            next_flight = k + 1 < nseg and self.flight[k + 1]
            for ax in range(3):
                if fixed_z and ax == 2:
                    K0[k + 1, 2] = zprof[k + 1]
                    continue
                var(k + 1, ax, 0)
                var(k + 1, ax, 1)
                if next_flight:
                    K0[k + 1, ax, 2] = self.ab[ax]
                else:
                    var(k + 1, ax, 2)
        self.ny = len(info)
        self.var_info = np.array(info, dtype=int).reshape(-1, 3)
        self.Ks, self.K0 = Ks[..., : self.ny], K0
        self.Kcat = np.concatenate([self.Ks[:-1], self.Ks[1:]], axis=2)  # (nseg, 3, 6, ny)
        self.K0cat = np.concatenate([K0[:-1], K0[1:]], axis=2)  # (nseg, 3, 6)
        self.nonlinear = not fixed_z and bool(np.any(self.var_info[:, 1] == 2))

    def _z_profile(self, z0, vz0, az0):
        """Fixed mode: (nk, 3) z states, quintic from the measured z state to the nominal."""
        T = max(float(self.params.height_transition_time), 1e-3)
        s = np.clip((self.knot_t - self.t_now) / T, 0.0, 1.0)
        w = hermite_weights(s, T)
        vec = np.array([z0, vz0, az0, self.h_rel, 0.0, 0.0])
        out = np.stack([wi @ vec for wi in w], axis=1)
        out[0] = (z0, vz0, az0)
        return out

    def maps(self, seg, s):
        """Affine maps of p, v, a at (segment, s) points: lin (N, 3, ny), off (N, 3) each."""
        seg = np.asarray(seg, dtype=int)
        Kc, K0c = self.Kcat[seg], self.K0cat[seg]
        out = []
        for w in hermite_weights(s, self.T[seg]):
            out.append((np.einsum("si,sain->san", w, Kc), np.einsum("si,sai->sa", w, K0c)))
        return out

    # -- samples and cost ----------------------------------------------------------------------
    def _build_samples(self):
        P = self.params
        stance = [k for k in range(len(self.segments)) if not self.flight[k]]
        n = [max(P.samples_per_phase, int(np.ceil(self.T[k] / P.max_sample_spacing - 1e-9)) + 1)
             for k in stance]
        seg = np.repeat(np.array(stance, dtype=int), n).astype(int)
        s = np.concatenate([np.linspace(0.0, 1.0, m) for m in n]) if n else np.zeros(0)
        self.sample_times = self.knot_t[seg] + s * self.T[seg]
        (self.P, self.Po), _, (self.A, self.Ao) = self.maps(seg, s)
        self.S = len(seg)
        rs, rn, rh = [], [], []
        for j, k in enumerate(seg):
            poly = self.segments[k].polygon
            rs.append(np.full(len(poly.h), j))
            rn.append(poly.G)
            rh.append(poly.h - poly.G @ self.origin[:2])
        self.rs = np.concatenate(rs) if rs else np.zeros(0, dtype=int)
        self.rn = np.concatenate(rn) if rn else np.zeros((0, 2))
        self.rh = np.concatenate(rh) if rh else np.zeros(0)
        # linear (iteration-independent) rows per sample, in metres: contact force
        # F/g >= min_normal_acceleration (>= 0 next to a flight phase, where F must reach 0),
        # F/g <= max_normal_acceleration, z in h_nom +- height_band
        g, Az, Pz = self.g, self.A[:, 2, :], self.P[:, 2, :]
        fl = np.concatenate([[False], self.flight, [False]])
        f_min = np.where(fl[seg] | fl[seg + 2], 0.0, P.min_normal_acceleration)
        Fo = (self.Ao[:, 2] + g) / g
        self.B = np.vstack([-Az / g, Az / g, Pz, -Pz])
        self.b_B = np.concatenate([Fo - f_min, P.max_normal_acceleration - Fo,
                                   self.h_rel + P.height_band - self.Po[:, 2],
                                   self.Po[:, 2] - (self.h_rel - P.height_band)])
        self.bs = np.tile(np.arange(self.S), 4)
        if P.terminal_dcm and self.S:
            self._terminal_rows(seg)
        self.row_sample = np.concatenate([self.rs, self.bs])
        # the sample at t_now is fixed by the measured state (unless a(t_now) is free)
        fixed0 = (seg == 0) & (s == 0.0) & bool(P.constrain_initial_acceleration)
        self.row_fixed = fixed0[self.row_sample]

    def _terminal_rows(self, seg):
        """Capturability at the end of the last stance segment: the DCM p_xy + v_xy / omega
        (omega = sqrt(g / h_nom)) inside the hull of the stance vertices of the last
        ``terminal_window`` seconds (a fall is then infeasible, hence flagged)."""
        P = self.params
        k = int(seg[-1])
        t_k = self.segments[k].t_end
        pts = [s.polygon.vertices for s in self.segments
               if not s.is_flight and s.t_end > t_k - P.terminal_window]
        poly = support_polygon(np.unique(np.round(np.vstack(pts), 9), axis=0), 0.0)
        om = np.sqrt(self.g / max(self.h_rel, 1e-3))
        lin = self.Ks[k + 1, :2, 0] + self.Ks[k + 1, :2, 1] / om  # (2, ny)
        off = self.K0[k + 1, :2, 0] + self.K0[k + 1, :2, 1] / om
        self.B = np.vstack([self.B, poly.G @ lin])
        self.b_B = np.concatenate([self.b_B, poly.h - poly.G @ (off + self.origin[:2])])
        self.bs = np.concatenate([self.bs, np.full(len(poly.h), self.S - 1)])

    def _build_cost(self):
        P = self.params
        xq, wq = gauss_legendre01(P.quadrature_points)
        nseg = len(self.segments)
        seg = np.repeat(np.arange(nseg), len(xq))
        s = np.tile(xq, nseg)
        w = np.tile(wq, nseg) * self.T[seg]
        tq = self.knot_t[seg] + s * self.T[seg]
        (Pq, Pqo), (Vq, Vqo), (Aq, Aqo) = self.maps(seg, s)
        vd = np.array([np.asarray(self.v_des(t), dtype=float).reshape(2) for t in tq])
        rows, tgt = [], []

        def add(weight, lin, off, target):
            sq = np.sqrt(weight)[:, None]
            rows.append((sq[..., None] * lin).reshape(-1, self.ny) if lin.ndim == 3
                        else sq * lin)
            tgt.append((sq * (target - off)).ravel() if off.ndim == 2
                       else (sq[:, 0] * (target - off)))

        add(P.w_acc * w, Aq, Aqo, 0.0)
        if P.w_acc_z > 0.0:
            add(P.w_acc_z * w, Aq[:, 2], Aqo[:, 2], 0.0)
        add(P.w_vel * w, Vq[:, :2], Vqo[:, :2], vd)
        add(P.w_height * w, Pq[:, 2], Pqo[:, 2], self.h_rel)
        st = ~self.flight[seg]
        if P.w_centroid > 0.0 and np.any(st):
            cseg = {k: centroid(self.segments[k].polygon.vertices) - self.origin[:2]
                    for k in set(seg[st].tolist())}
            cen = np.array([cseg[k] for k in seg[st]])
            add(P.w_centroid * w[st], Pq[st, :2], Pqo[st, :2], cen)
        self.R, self.t = np.vstack(rows), np.concatenate(tgt)
        self.H = 2.0 * (self.R.T @ self.R + P.w_reg * np.eye(self.ny))
        self.f = -2.0 * self.R.T @ self.t
        # QP variable scaling y = D x (Jacobi: unit Hessian diagonal; the knot accelerations
        # are only weakly penalised, unscaled condition numbers reach 1e8..1e16 otherwise)
        self.D = 1.0 / np.sqrt(np.diag(self.H))

    # -- constraints ---------------------------------------------------------------------------
    def _zmp_terms(self, y):
        p = self.P @ y + self.Po
        a = self.A @ y + self.Ao
        rs, rn = self.rs, self.rn
        F = a[:, 2] + self.g
        npx = np.einsum("rc,rc->r", rn, p[rs, :2]) - self.rh
        nax = np.einsum("rc,rc->r", rn, a[rs, :2])
        return p, a, F, npx, nax, F[rs] * npx - p[rs, 2] * nax

    def constraints(self, y):
        """All constraint rows linearised at y: (C, c) with C y <= c (ZMP rows, then bounds)."""
        p, a, F, npx, nax, f = self._zmp_terms(y)
        rs, rn = self.rs, self.rn
        nP = np.einsum("rc,rcn->rn", rn, self.P[rs, :2, :])
        nA = np.einsum("rc,rcn->rn", rn, self.A[rs, :2, :])
        grad = (F[rs, None] * nP + npx[:, None] * self.A[rs, 2, :]
                - nax[:, None] * self.P[rs, 2, :] - p[rs, 2, None] * nA)
        return (np.vstack([grad / self.g, self.B]),
                np.concatenate([(grad @ y - f) / self.g, self.b_B]))

    def _row_residuals(self, y):
        f = self._zmp_terms(y)[-1] / self.g
        return f, self.B @ y - self.b_B

    def sample_violations(self, y):
        """Per-sample exact violation (S,) >= 0: max over its ZMP and bound rows [m]."""
        fz, fb = self._row_residuals(y)
        v = np.zeros(self.S)
        np.maximum.at(v, self.row_sample, np.concatenate([fz, fb]))
        return v

    def violations(self, y) -> tuple[float, float, float]:
        """Max violations at the samples, >= 0 [m]: (ZMP rows, bound rows, rows at t_now).

        The first two leave out the sample at t_now when it is fixed by the measured state
        (nothing the plan can change); the third is that sample alone (0 if not fixed).
        """
        fz, fb = self._row_residuals(y)
        r = np.concatenate([fz, fb])
        nz, live = len(fz), ~self.row_fixed
        return (float(np.max(fz[live[:nz]], initial=0.0)),
                float(np.max(fb[live[nz:]], initial=0.0)),
                float(np.max(r[self.row_fixed], initial=0.0)))

    def solve_qp_at(self, y):
        """QP linearised at y: hard constraints first, per-sample slacks if infeasible.

        Rows not depending on y (fixed by the measured state) are left out: their violation
        cannot be changed and is only reported. -> (y_new or None, message, softened).
        """
        P, D, ny = self.params, self.D, self.ny
        C, c = self.constraints(y)
        C = C * D
        live = np.max(np.abs(C), axis=1, initial=0.0) > 1e-12
        C, c, rows = C[live], c[live], self.row_sample[live]
        H = self.H * np.outer(D, D)
        f = self.f * D
        x, msg = solve_qp(H, f, C, c, P.solver)
        if x is not None:
            return D * x, msg, False
        # infeasible: one slack per sample, f_r <= s_j, cost slack_weight s_j^2 (s_j >= 0 is
        # implied: a negative slack only tightens). Slacks scaled to a unit Hessian diagonal.
        S, ds = self.S, 1.0 / np.sqrt(2.0 * P.slack_weight)
        E = np.zeros((len(rows), S))
        E[np.arange(len(rows)), rows] = ds
        Hs = np.eye(ny + S)
        Hs[:ny, :ny] = H
        fs = np.concatenate([f, np.zeros(S)])
        xs, msg_s = solve_qp(Hs, fs, np.hstack([C, -E]), c, P.solver)
        if xs is None:
            return None, f"{msg}; with slacks: {msg_s}", True
        return D * xs[:ny], f"{msg_s} (constraints softened)", True

    def merit(self, y) -> float:
        """Cost + merit_weight * sum_j v_j + slack_weight * sum_j v_j^2 (exact violations)."""
        P = self.params
        r = self.R @ y - self.t
        v = self.sample_violations(y)
        return float(r @ r + P.w_reg * y @ y + P.merit_weight * v.sum() + P.slack_weight * v @ v)

    def sqp(self, y, n_iter, n_max=None):
        """Up to ``n_iter`` iterations, continued up to ``n_max`` while the violation exceeds
        ``feasibility_tol``. -> (y or None if the first QP failed, QPs solved, violation
        history, messages)."""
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
            if stop or step < P.step_tol or (it + 1 >= n_iter
                                             and hist[-1] <= P.feasibility_tol):
                break
        return y_ok, iters, hist, msgs

    def warm_start(self, prev) -> np.ndarray:
        """Linearisation point: the previous plan at the new knots; beyond its end, x-y moving
        on at its final velocity, z at the nominal height, zero acceleration."""
        st = np.stack([prev.spline.evaluate(self.knot_t, d) for d in range(3)], axis=-1)
        dt = self.knot_t - prev.end_time
        late = dt > 0.0
        if np.any(late):
            pe, ve = prev.position(prev.end_time), prev.velocity(prev.end_time)
            st[late, :2, 0] = pe[:2] + dt[late, None] * ve[:2]
            st[late, :2, 1] = ve[:2]
            st[late, 2, :] = (self.h_rel + self.origin[2], 0.0, 0.0)
            st[late, :, 2] = 0.0
        k, ax, d = self.var_info.T
        return st[k, ax, d] - np.where(d == 0, self.origin[ax], 0.0)

    def cold_start(self) -> np.ndarray:
        """Guess: x-y moving at v_des(t_now) from the measured position, z at the nominal."""
        vd = np.asarray(self.v_des(self.t_now), dtype=float).reshape(2)
        y = np.zeros(self.ny)
        for i, (k, ax, d) in enumerate(self.var_info):
            if ax < 2 and d < 2:
                y[i] = vd[ax] * (self.knot_t[k] - self.t_now if d == 0 else 1.0)
            elif ax == 2 and d == 0:
                y[i] = self.h_rel
        return y

    def spline(self, y) -> QuinticSpline:
        knots = self.Ks @ y + self.K0  # (nk, 3, 3)
        knots[:, :, 0] += self.origin
        return QuinticSpline(self.knot_t, hermite_coefficients(knots, self.T))
