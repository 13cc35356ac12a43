"""The state estimator's measurement update: the leg kinematics of the stance feet, one stacked
EKF update per tick (a mixin of `state_estimator.StateEstimator`, whose docstring has the state,
the process model and the faults).

**Measurements** (foot i in stance; s_i its sphere centre in S from the encoders, J_i its leg
Jacobian in S, r the foot radius: the contact point is s_c = s_i − (r + f_z/k) Rᵀe_z, rolling,
with the foot's compliance k under the normal force f_z):

    position:  s_c = R̂ᵀ(c_i − p) + n_p,    H: δp −R̂ᵀ, δθ R̂ᵀ[c_i − p]×, δc_i R̂ᵀ
               R_p = (σ_k² I + J_i σ_q² J_iᵀ) / trust_i
    velocity:  0 = v + R̂ u_i + n_v,   u_i = ω × s_i + J_i q̇_i − r ω_f,i × (R̂ᵀe_z),
               H: δv I, δθ −[R̂u_i]×, δb_g R̂[s_i]×;   R_v = (diag σ_v² + R̂J_i σ_q̇² J_iᵀR̂ᵀ) / trust_i

(ω_f,i the foot link's angular rate: rolling without slip keeps the contact point still.)
One stacked update K = P Hᵀ S⁻¹ (Cholesky, LAPACK potrf/potrs), P ← (I − KH) P, x ← x ⊞ K y.

**Contacts.** A foot is in stance when the schedule and its normal force agree (≥ 82 N, Pronto's
ANYmal B threshold, or half its share of the weight if lower); its trust ramps from 0.01 to 1
over `trust_ramp_s` after touchdown (the linear KF's ramp). When only one of the two says
contact, the foot is uncertain: velocity row only, noise × 100. Until the ramp ends the contact
point is re-anchored each tick, c_i = p + R s_c, its covariance rows from δc_i = δp − [R s_c]× δθ
(+ kinematic noise): the limit of the RSS 2012 filter's infinite swing-foot process noise. A
stance foot whose 3-row innovation is beyond the χ²(3) gate at full trust (a slip) is left out
and re-anchored, its trust ramping up again: the estimate does not jump. A slower slide is taken
up by σ_c (the feet creep in turns). On soft ground a stance contact point sinks at ṡ =
(`ground_sink_rate` + `ground_compliance`·f_z)·exp(−τ/`ground_settling_time`) (c_i,z, velocity
row; τ the foot's stance time: the sim's SAP contact settles ∝ load, ~2 mm in a trot stance).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dpotrf, dpotrs

from alma.common.so3 import skew
from alma.estimation import filter_index as ix
from alma.estimation.estimator_layout import N_FEET, NE, EstimatorInputs
from alma.estimation.filter_index import I3


class StanceUpdate:
    """The update half of `StateEstimator` (its constants: config, R_BS, p_BS, radius, leg_joints,
    dt, the noise blocks _Rv, _Rp, _sq2, _sqd2 and the χ² gate; `_inject` the ⊞)."""

    def _trust(self, u: EstimatorInputs, book) -> np.ndarray:
        """Trust per foot: 0 swing, `uncertain_trust` uncertain, ramp to 1 in stance (stance
        time updated)."""
        c = self.config
        sched = np.asarray(u.contact_schedule, float) > 0.5
        share = (
            c.stance_force_fraction * c.robot_weight / max(1, int(sched.sum()))
        )  # 0 without a weight
        limit = (
            min(c.stance_force_threshold, share) if c.robot_weight > 0 else c.stance_force_threshold
        )
        force = np.asarray(u.foot_force_z, float) >= limit
        st = book[ix.ST]
        stance = sched & force
        new = stance & (st < 0)
        st[~stance] = -1.0
        st[stance & ~new] += self.dt
        st[new] = 0.0
        ramp = np.clip(st / c.trust_ramp_s, c.uncertain_trust, 1.0) if c.trust_ramp_s > 0 else 1.0
        trust = np.where(stance, ramp, 0.0)
        trust[sched ^ force] = c.uncertain_trust
        return trust

    def _contacts_and_update(self, x, P, imu, u: EstimatorInputs, book, sink_rate):
        c = self.config
        trust = self._trust(u, book)
        feet = np.flatnonzero(trust > 0.0)
        if feet.size == 0:
            return x, P
        R = x[ix.XR].reshape(3, 3)
        RT = R.T
        w = imu[3:6] - x[ix.XBG]
        up_S = R[2]  # Rᵀ e_z
        st = book[ix.ST]
        # the stance legs in S (rows: vᵀ R_BS = (R_BSᵀ v)ᵀ)
        J = np.matmul(self.R_BS.T, np.asarray(u.foot_jacobians, float)[feet])  # (n, 3, 3)
        s = (
            np.asarray(u.foot_positions, float)[feet] - self.p_BS
        ) @ self.R_BS  # (n, 3) sphere centres
        sink = (
            np.maximum(np.asarray(u.foot_force_z, float)[feet], 0.0) / c.foot_stiffness
            if c.foot_stiffness > 0
            else np.zeros(feet.size)
        )
        s_c = s - np.outer(self.radius + sink, up_S)  # contact points
        qd = np.asarray(u.joint_velocities, float)[self.leg_joints[feet]]  # (n, 3)
        w_f = (
            w
            + np.einsum("nij,nj->ni", np.asarray(u.foot_rotational_jacobians, float)[feet], qd)
            @ self.R_BS
        )
        # u_i = ω × s + J q̇ − r ω_f × up, row by row (a × b = [a]× b, so rows: b @ [a]×ᵀ)
        ui = s @ skew(w).T + np.einsum("nij,nj->ni", J, qd) + self.radius * (w_f @ skew(up_S).T)
        RJ = np.matmul(R, J)
        settling = (st[feet] >= 0) & (
            st[feet] < c.trust_ramp_s
        )  # touchdown, until the foot has settled
        for k in np.flatnonzero(settling):
            self._anchor(x, P, feet[k], R, s_c[k], RJ[k])
        conf = np.flatnonzero(
            (st[feet] >= 0) & ~settling
        )  # confirmed stance: the contact point too
        nf, nc = feet.size, conf.size
        nb = nf + nc
        m = 3 * nb
        H = np.zeros((m, NE))
        Hv = H[: 3 * nf].reshape(nf, 3, NE)
        Rui = ui @ RT
        Hv[:, :, 3:6] = I3
        Hv[:, :, 6:9] = -skew(Rui)
        Hv[:, :, 24:27] = np.matmul(R, skew(s))
        y = np.empty(m)
        yv = -(x[ix.XV] + Rui)  # the contact point's velocity: 0, or sinking
        yv[:, 2] -= np.where(st[feet] >= 0, sink_rate[feet], 0.0)
        y[: 3 * nf] = yv.ravel()
        blocks = np.empty((nb, 3, 3))
        blocks[:nf] = (self._Rv + np.matmul(RJ, RJ.transpose(0, 2, 1)) * self._sqd2) / trust[feet][
            :, None, None
        ]
        owner = np.concatenate([feet, feet[conf]])
        if nc:
            fc = feet[conf]
            d = x[ix.XC].reshape(N_FEET, 3)[fc] - x[ix.XP]
            Hp = H[3 * nf :].reshape(nc, 3, NE)
            Hp[:, :, 0:3] = -RT
            Hp[:, :, 6:9] = np.matmul(RT, skew(d))
            cols = ix.C0 + 3 * fc[:, None] + np.arange(3)  # (nc, 3)
            Hp[np.arange(nc)[:, None, None], np.arange(3)[None, :, None], cols[:, None, :]] = RT
            y[3 * nf :] = (s_c[conf] - d @ R).ravel()
            Jc = J[conf]
            blocks[nf:] = (self._Rp + np.matmul(Jc, Jc.transpose(0, 2, 1)) * self._sq2) / trust[fc][
                :, None, None
            ]
        PHt = P @ H.T
        S = H @ PHt
        diag = (np.arange(nb), slice(None), np.arange(nb), slice(None))
        Sb = S.reshape(nb, 3, nb, 3)
        # slip: a stance foot with a 3-row block beyond the χ²(3) gate is left out and re-anchored;
        # gated at full trust (a foot that slipped stays out while its trust ramps up again)
        trusted = np.concatenate([trust[feet], trust[feet[conf]]])
        gate_S = Sb[diag] + blocks * np.where(st[owner] >= 0, trusted, 1.0)[:, None, None]
        Sb[diag] += blocks
        yb = y.reshape(nb, 3)
        d2 = np.einsum("ki,ki->k", yb, np.linalg.solve(gate_S, yb[..., None])[..., 0])
        out = d2 > c.slip_gate  # left out this tick (an uncertain foot: just that)
        slipped = np.unique(owner[out & (st[owner] >= 0)]) if out.any() else owner[:0]
        # every stance foot left out: no leg agrees with the prediction (beyond the gate too)
        stance = feet[st[feet] >= 0]
        all_out = stance.size > 0 and bool(np.isin(stance, slipped).all())
        if out.any():
            keep = ~np.repeat(out | np.isin(owner, slipped), 3)
            H, y, PHt, S = H[keep], y[keep], PHt[:, keep], S[np.ix_(keep, keep)]
        if y.size:
            L, info = dpotrf(S, lower=True)  # S = L Lᵀ (Cholesky)
            if info != 0:
                return x, P  # not positive definite: keep the prediction
            sol, _ = dpotrs(L, np.column_stack([PHt.T, y]), lower=True)  # S⁻¹ [H P, y]
            K = sol[:, :NE].T
            nis = float(y @ sol[:, NE])
            x = self._inject(x, K @ y)
            P = P - K @ PHt.T
            P = 0.5 * (P + P.T)
            book[ix.B["nis"]] = nis
            book[ix.B["rows"]] = float(y.size)
            book[ix.B["gate_streak"]] = (
                book[ix.B["gate_streak"]] + 1 if nis > self._gate[y.size - 1] or all_out else 0.0
            )
        elif all_out:
            book[ix.B["gate_streak"]] += 1
        if slipped.size:
            R = x[ix.XR].reshape(3, 3)
            for i in slipped:
                k = int(np.flatnonzero(feet == i)[0])
                self._anchor(x, P, i, R, s_c[k], R @ J[k])
                book[ix.SLIPPED][i] = 1.0
                st[i] = 0.0  # the trust ramps up again
            book[ix.B["slips"]] += slipped.size
        return x, P

    def _anchor(self, x, P, i, R, s_c, RJ) -> None:
        """Re-anchors foot i's contact point at c_i = p + R s_c (in place), its covariance from
        δc_i = δp − [R s_c]× δθ plus the kinematic noise."""
        Rs = R @ s_c
        x[ix.XC][3 * i : 3 * i + 3] = x[ix.XP] + Rs
        G = np.zeros((3, 9))  # over δp, δv, δθ
        G[:, 0:3] = I3
        G[:, 6:9] = -skew(Rs)
        ci = ix.foot(i)
        row = G @ P[0:9]
        P[ci, :] = row
        P[:, ci] = row.T
        P[ci, ci] = row[:, 0:9] @ G.T + self._Rp + RJ @ RJ.T * self._sq2
