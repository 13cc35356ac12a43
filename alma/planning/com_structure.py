"""What the COM problem's transcription owes to the segment durations T_k and the flight pattern
alone (:class:`ComStructure`: sample and quadrature maps, Hessian, Jacobi scaling), cached by the
planner under :func:`structure_key`; the notation is :mod:`alma.planning.com_problem`'s."""

from __future__ import annotations

import numpy as np

from alma.planning.com_spline import gauss_legendre01, hermite_weights


def _cat(L):
    """(K+1, 3, ...) knot quantities -> (K, 6, ...) per segment: (p, v, a) at both ends."""
    return np.concatenate([L[:-1], L[1:]], axis=1)


class ComStructure:
    """The part of the problem fixed by the durations ``T`` (K,) and ``flight`` (K,) flags.

    Shared by every cached re-plan: nothing may write into its arrays (they are not flagged
    read-only because quadprog / daqp reject read-only buffers)."""

    def __init__(self, params, T, flight, fixed_z: bool):
        P = params
        self.T, self.flight = T, flight = np.asarray(T, float), np.asarray(flight, bool)
        self.fixed_z, self.n_axes = fixed_z, 2 if fixed_z else 3
        nk = len(T) + 1
        # free knot states of one axis: p, v after every stance segment, a unless flight follows
        nxt = np.append(flight[1:], False)
        free = np.zeros((nk, 3), dtype=bool)
        free[0, 2] = not flight[0] and not P.constrain_initial_acceleration
        free[1:, :2] = ~flight[:, None]
        free[1:, 2] = ~flight & ~nxt
        self.free, self.kd = free, np.argwhere(free)  # kd (n, 2): (knot, derivative)
        self.n = n = len(self.kd)
        self.ny = n * self.n_axes
        L = np.zeros((nk, 3, n))
        L[self.kd[:, 0], self.kd[:, 1], np.arange(n)] = 1.0
        for k in np.flatnonzero(flight):  # ballistic: the end knot follows the start knot
            L[k + 1, 0] = L[k, 0] + T[k] * L[k, 1]
            L[k + 1, 1] = L[k, 1]
        self.L, Lc = L, _cat(L)
        self._samples(P, Lc)
        self._cost(P, Lc)
        if fixed_z:  # prescribed z: weights of (z0, vz0, az0, h, 0, 0) at the knots
            Tz = max(float(P.height_transition_time), 1e-3)
            sz = np.clip(np.concatenate([[0.0], np.cumsum(T)]) / Tz, 0.0, 1.0)
            self.Wz = np.stack(hermite_weights(sz, Tz), axis=1)  # (nk, 3, 6)

    def _samples(self, P, Lc):
        """ZMP / bound samples: ``samples_per_phase`` or more per stance segment, end points
        included; maps ``M_p``, ``M_a`` (S, n) and the z bound rows (4 S, n_z)."""
        T, flight = self.T, self.flight
        stance = np.flatnonzero(~flight)
        cnt = np.maximum(
            P.samples_per_phase, np.ceil(T[stance] / P.max_sample_spacing - 1e-9).astype(int) + 1
        )
        seg = np.repeat(stance, cnt)
        first = np.repeat(np.cumsum(cnt) - cnt, cnt)
        s = (np.arange(len(seg)) - first) / np.repeat(cnt - 1, cnt)
        self.seg, self.s, self.S = seg, s, len(seg)
        self.stance, self.sample_stance = stance, np.repeat(np.arange(len(stance)), cnt)
        w0, _, w2 = hermite_weights(s, T[seg])
        self.Wp, self.Wa = w0, w2
        self.Mp = np.einsum("si,sin->sn", w0, Lc[seg])
        self.Ma = np.einsum("si,sin->sn", w2, Lc[seg])
        fl = np.concatenate([[False], flight, [False]])
        # F/g >= f_min (0 next to a flight phase, where F must reach 0)
        self.f_min = np.where(fl[seg] | fl[seg + 2], 0.0, P.min_normal_acceleration)
        self.fixed0 = bool(P.constrain_initial_acceleration) & (seg == 0) & (s == 0.0)

    def _cost(self, P, Lc):
        """Gauss-Legendre quadrature of the cost: H and the operators E (n, Nq) giving the
        linear term ``f_ax = E_a a0_ax + E_v (v0_ax - v_des) + E_c (p0_ax - c) [+ E_h ...]``."""
        T, nseg = self.T, len(self.T)
        xq, wq = gauss_legendre01(P.quadrature_points)
        self.segq = segq = np.repeat(np.arange(nseg), len(xq))
        sq = np.tile(xq, nseg)
        w = np.tile(wq, nseg) * T[segq]
        self.Wq = hermite_weights(sq, T[segq])
        Mp, Mv, Ma = (np.einsum("qi,qin->qn", wi, Lc[segq]) for wi in self.Wq)
        st = ~self.flight[segq]
        self.tq_rel = np.concatenate([[0.0], np.cumsum(T)])[segq] + sq * T[segq]
        self.Ea = 2.0 * P.w_acc * w * Ma.T
        self.Ev = 2.0 * P.w_vel * w * Mv.T
        self.Ec = 2.0 * P.w_centroid * w * st * Mp.T
        reg = 2.0 * P.w_reg * np.eye(self.n)
        Hxy = self.Ea @ Ma + self.Ev @ Mv + self.Ec @ Mp + reg
        blocks = [Hxy, Hxy]
        if not self.fixed_z:
            self.Eaz = 2.0 * (P.w_acc + P.w_acc_z) * w * Ma.T
            self.Eh = 2.0 * P.w_height * w * Mp.T
            blocks.append(self.Eaz @ Ma + self.Eh @ Mp + reg)
        H = np.zeros((self.ny, self.ny))
        for i, b in enumerate(blocks):
            H[i * self.n : (i + 1) * self.n, i * self.n : (i + 1) * self.n] = b
        # QP variable scaling y = D x (Jacobi: unit Hessian diagonal; the knot accelerations
        # are only weakly penalised, unscaled condition numbers reach 1e8..1e16 otherwise).
        # Only the scaled Hessian Hs = D H D is kept (memory of the cached structures).
        self.D = 1.0 / np.sqrt(np.diag(H))
        self.Hs = H * np.outer(self.D, self.D)


def structure_key(T, flight) -> tuple:
    """Cache key of a :class:`ComStructure`: durations rounded to 1e-10 s, flight flags."""
    return tuple(np.round(np.asarray(T, float) * 1e10).astype(np.int64).tolist()), tuple(
        bool(f) for f in flight
    )
