"""The base state estimator: an EKF fusing the IMU with the leg kinematics of stance feet.

**Which filter, and why.** Of the three anchors — ANYmal's two-state implicit filter (TSIF,
Bloesch et al., RA-L 2018, the paper's [21]), the EKF of Bloesch et al. (RSS 2012, "State
estimation for legged robots — consistent fusion of leg kinematics and IMU") and the linear KF
of Cheetah-Software / legged_control — this is the RSS 2012 EKF, with two additions from the
others (a leg-velocity measurement as in Pronto and the linear KF, a contact trust ramp as in
the linear KF). Why:
- the raw IMU is the input here: the linear KF needs the attitude from elsewhere (the IMU's own
  AHRS on the Mini Cheetah), and does not estimate the IMU biases; a gyro bias of 0.17 °/s (the
  MTi-100's turn-on repeatability) alone would break the 1° yaw-drift target in 6 s;
- with footholds as states the gyroscope's yaw bias is observable whenever a foot is down
  (the body's yaw relative to fixed footholds), and the accelerometer bias is too, up to the
  direction that is unobservable standing still (Bloesch 2012, Hartley 2018);
- it is plain matrix algebra over fixed sizes (27 error states, ≤ 24 rows): one prediction, one
  stacked update, no iterations (TSIF solves its implicit residuals iteratively each tick).

**State** (`estimator_layout`): x = [p, v, R, c_1..4, b_a, b_g]: the IMU frame S's position,
velocity and attitude R = R_WS in W, foot i's world contact point c_i, the IMU biases; error
state δ = [δp, δv, δθ, δc_i, δb_a, δb_g] with R = Exp(δθ) R̂. The memory holds the estimate at
the last tick's time: each tick predicts over the interval its IMU sample ends, then updates.

**Process model** (IMU sample f̃, ω̃ held over the tick Δt; f = f̃ − b_a, ω = ω̃ − b_g):

    p⁺ = p + v Δt + ½ (R f + g) Δt²,   v⁺ = v + (R f + g) Δt,   R⁺ = R Exp(ω Δt),
    c_i⁺ = c_i (+ random walk σ_c while in stance),   b⁺ = b (+ random walks)

    δp⁺ = δp + Δt δv − ½Δt² [Rf]× δθ − ½Δt² R δb_a,    δv⁺ = δv − Δt [Rf]× δθ − Δt R δb_a,
    δθ⁺ = δθ − Δt R δb_g;   P⁺ = F P Fᵀ + Q,  Q = diag(σ_a²Δt³/3, σ_a²Δt, σ_g²Δt, σ_c²Δt, K_a²Δt, K_g²Δt)

(F = I + E with E non-zero in 9 rows: F P Fᵀ = P + EP + (EP)ᵀ + EPEᵀ.)

The accelerometer's gravity direction corrects the attitude through the −[Rf]× δθ coupling:
a roll or pitch error tilts the predicted acceleration, which the kinematics see as velocity.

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

**Faults and observability.** A non-finite IMU sample is replaced by the last finite one (the
prediction goes on; counted, flagged); non-finite encoders skip the update (joints held).
Divergence (latched, `DIVERGED_*`): σ of v or roll/pitch beyond a bound, the normalised
innovation squared beyond χ²(m) for N ticks in a row, or a non-finite state. Absolute x, y and
yaw are unobservable (Hartley et al., RSS 2018): their σ is capped by a congruence P ← D P D
(D scales x or y of p and every c_i, or δθ_z), which keeps P ≥ 0.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix
from scipy.linalg.lapack import dpotrf, dpotrs
from scipy.stats import chi2

from alma.estimation.estimator_layout import (
    BOOK,
    DIVERGED_COVARIANCE,
    DIVERGED_INNOVATION,
    DIVERGED_NON_FINITE,
    ERROR,
    MEMORY,
    N_FEET,
    NE,
    NOMINAL,
    STATUS,
    EstimatorConfig,
    EstimatorInputs,
    EstimatorOutput,
)

_P, _V, _TH = ERROR.slice("p"), ERROR.slice("v"), ERROR.slice("theta")
_BA, _BG = ERROR.slice("b_a"), ERROR.slice("b_g")
_C0 = ERROR.slice("c").start
_XP, _XV, _XR = NOMINAL.slice("p"), NOMINAL.slice("v"), NOMINAL.slice("R")
_XC, _XBA, _XBG = NOMINAL.slice("c"), NOMINAL.slice("b_a"), NOMINAL.slice("b_g")
_MX, _MP, _MB = MEMORY.slice("x"), MEMORY.slice("P"), MEMORY.slice("book")
_I3 = np.eye(3)
_B = {
    name: BOOK.index(name)
    for name in BOOK.names
    if BOOK.slice(name).stop - BOOK.slice(name).start == 1
}
_ST, _LAST_IMU = BOOK.slice("stance_time"), BOOK.slice("last_imu")
_LAST_Q, _LAST_QD, _SLIPPED = (
    BOOK.slice("last_q_j"),
    BOOK.slice("last_qd_j"),
    BOOK.slice("slipped_now"),
)
_STATUS_FROM_BOOK = np.array(
    [_B.get(name, 0) for name in STATUS.names]
)  # (feet_in_stance: computed)
_FEET_IN_STANCE = STATUS.index("feet_in_stance")

_SKEW = np.zeros((3, 9))  # vec([a]×) = a @ _SKEW (row-major vec)
_SKEW[0, [5, 7]] = [-1.0, 1.0]
_SKEW[1, [2, 6]] = [1.0, -1.0]
_SKEW[2, [1, 3]] = [-1.0, 1.0]


def skew(a: np.ndarray) -> np.ndarray:
    """[a]× of a 3-vector, or the stack of them for an (n, 3) array."""
    a = np.asarray(a, float)
    return (a @ _SKEW).reshape(a.shape[:-1] + (3, 3))


def exp_so3(phi: np.ndarray) -> np.ndarray:
    """Exp(φ) = I + sin θ [u]× + (1 − cos θ) [u]×², θ = |φ| (Rodrigues; second order below 1e-8 rad)."""
    t2 = float(phi @ phi)
    K = skew(phi)
    if t2 < 1e-16:
        return _I3 + K + 0.5 * (K @ K)
    t = math.sqrt(t2)
    return _I3 + (math.sin(t) / t) * K + ((1.0 - math.cos(t)) / t2) * (K @ K)


def rotation_from_wxyz(q: np.ndarray) -> np.ndarray:
    return RotationMatrix(Quaternion(q / np.linalg.norm(q))).matrix()


def wxyz_from_rotation(R: np.ndarray) -> np.ndarray:
    q = RotationMatrix(R).ToQuaternion().wxyz()
    return q if q[0] >= 0 else -q


def _orthonormal(R: np.ndarray) -> np.ndarray:
    """One Newton step of the polar decomposition, R (3I − RᵀR)/2: keeps R a rotation to rounding."""
    return R @ (1.5 * _I3 - 0.5 * (R.T @ R))


_c = lambda i: slice(_C0 + 3 * i, _C0 + 3 * i + 3)  # noqa: E731 - foot i's contact point in δ


class StateEstimator:
    """The filter's constants; every method is pure (memory in → memory out).

    R_BS, p_BS: the IMU frame S in the base frame B. foot_radius: the foot sphere's radius.
    leg_joints: (4, 3) indices of each leg's joints in the 18-joint vectors (legs LF, RF, LH, RH).
    """

    def __init__(
        self,
        config: EstimatorConfig,
        R_BS: np.ndarray,
        p_BS: np.ndarray,
        foot_radius: float,
        leg_joints: np.ndarray,
        n_joints: int = 18,
    ):
        config.check()
        self.config = c = config
        self.R_BS, self.p_BS = np.asarray(R_BS, float), np.asarray(p_BS, float)
        self.radius, self.n_joints = float(foot_radius), n_joints
        self.leg_joints = np.asarray(leg_joints, int).reshape(N_FEET, 3)
        self.dt = dt = 1.0 / c.rate_hz
        self.g = np.asarray(c.gravity, float)
        q = np.zeros(NE)
        q[_P], q[_V] = c.accel_noise_density**2 * dt**3 / 3.0, c.accel_noise_density**2 * dt
        q[_TH] = c.gyro_noise_density**2 * dt
        q[_BA], q[_BG] = c.accel_bias_walk**2 * dt, c.gyro_bias_walk**2 * dt
        self._q_diag, self._q_foot = q, c.foothold_walk**2 * dt
        self._Rv = np.diag(np.asarray(c.kinematic_velocity_sigma, float) ** 2)
        self._Rp = c.kinematic_position_sigma**2 * _I3
        self._sq2, self._sqd2 = (
            c.encoders.resolution**2 / 12.0 + c.encoders.position_noise**2,
            c.encoders.velocity_noise**2,
        )
        self._gate = chi2.ppf(
            c.divergence_probability, np.arange(1, 6 * N_FEET + 1)
        )  # by row count

    # ---- memory ---------------------------------------------------------------------------
    def initial_memory(self, q0: np.ndarray, v0: np.ndarray | None = None) -> np.ndarray:
        """The filter at the base state q0 (25; v0 (24), default at rest), no foot anchored yet."""
        q0 = np.asarray(q0, float)
        v0 = np.zeros(6 + self.n_joints) if v0 is None else np.asarray(v0, float)
        R_WB = rotation_from_wxyz(q0[0:4])
        R_WS = R_WB @ self.R_BS
        w_W = v0[0:3]
        m = np.zeros(MEMORY.size)
        x = m[_MX]
        x[_XP] = q0[4:7] + R_WB @ self.p_BS
        x[_XV] = v0[3:6] + np.cross(w_W, R_WB @ self.p_BS)
        x[_XR] = R_WS.ravel()
        m[_MP] = np.diag(self.initial_covariance_diagonal()).ravel()
        book = m[_MB]
        book[_ST] = -1.0
        book[_LAST_IMU] = np.concatenate([-(R_WS.T @ self.g), R_WS.T @ w_W])
        book[_LAST_Q] = q0[7:]
        book[_LAST_QD] = v0[6:]
        return m

    def initial_covariance_diagonal(self) -> np.ndarray:
        """diag(P₀) in δ's order."""
        c = self.config
        P = np.zeros(NE)
        P[_P], P[_V] = c.initial_position_sigma**2, c.initial_velocity_sigma**2
        P[_TH] = np.array([c.initial_roll_pitch_sigma] * 2 + [c.initial_yaw_sigma]) ** 2
        P[_C0 : _C0 + 3 * N_FEET] = c.max_xy_sigma**2  # unanchored: replaced at touchdown
        b0 = c.initial_bias_scale * np.array([c.imu.accel_turn_on_bias, c.imu.gyro_turn_on_bias])
        P[_BA.start :] = np.repeat(b0**2, 3)
        return P

    @staticmethod
    def unpack(memory: np.ndarray):
        """(x, P, book) copies out of a memory vector."""
        m = np.array(memory, float)
        return m[_MX], m[_MP].reshape(NE, NE), m[_MB]

    @staticmethod
    def pack(x: np.ndarray, P: np.ndarray, book: np.ndarray) -> np.ndarray:
        return np.concatenate([x, P.ravel(), book])

    # ---- one tick ---------------------------------------------------------------------------
    def step(self, memory: np.ndarray, u: EstimatorInputs) -> tuple[np.ndarray, EstimatorOutput]:
        """One 400 Hz tick: predict with the IMU, update with the stance feet."""
        x0, P0, book = self.unpack(memory)
        book[_B["ticks"]] += 1
        imu = np.asarray(u.imu, float)
        imu_ok = imu.shape == (6,) and bool(np.isfinite(imu).all())
        book[_B["imu_rejected_now"]] = 0.0 if imu_ok else 1.0
        if imu_ok:
            book[_LAST_IMU] = imu
        else:
            book[_B["imu_rejected"]] += 1
            imu = book[_LAST_IMU].copy()
        enc_ok = bool(
            np.isfinite(u.joint_positions).all()
            and np.isfinite(u.joint_velocities).all()
            and np.isfinite(u.foot_positions).all()
            and np.isfinite(u.foot_jacobians).all()
            and np.isfinite(u.foot_rotational_jacobians).all()
        )
        book[_B["encoder_rejected_now"]] = 0.0 if enc_ok else 1.0
        if enc_ok:
            book[_LAST_Q] = u.joint_positions
            book[_LAST_QD] = u.joint_velocities
        else:
            book[_B["encoder_rejected"]] += 1
        # the memory holds the estimate at the previous tick's time (the initial one at tick 0's):
        # predict over the interval this IMU sample ends, then update with this tick's kinematics
        c = self.config
        sink = c.ground_sink_rate + c.ground_compliance * np.maximum(u.foot_force_z, 0.0)
        if c.ground_settling_time > 0:  # (τ: the stance time the last tick stored)
            sink = sink * np.exp(-np.maximum(book[_ST], 0.0) / c.ground_settling_time)
        x, P = (
            (x0.copy(), P0.copy())
            if book[_B["ticks"]] == 1
            else self._predict(x0, P0, imu, book, sink)
        )
        book[_SLIPPED] = 0.0
        book[_B["nis"]] = book[_B["rows"]] = 0.0
        if enc_ok:
            x, P = self._contacts_and_update(x, P, imu, u, book, sink)
        else:
            st = book[_ST]
            st[st >= 0] += self.dt
        self._bound_unobservable(P)
        if not (np.isfinite(x).all() and np.isfinite(P).all()):
            x, P = x0, P0  # keep the last finite state
            book[_B["diverged"]] = book[_B["diverged"]] or DIVERGED_NON_FINITE
        self._check_divergence(P, book)
        memory = self.pack(x, P, book)
        return memory, self.output(memory)

    def _predict(self, x, P, imu, book, sink):
        dt, g = self.dt, self.g
        x = x.copy()
        R = x[_XR].reshape(3, 3)
        f = imu[0:3] - x[_XBA]
        w = imu[3:6] - x[_XBG]
        Rf = R @ f
        a = Rf + g
        x[_XP] += x[_XV] * dt + 0.5 * a * dt * dt
        x[_XV] += a * dt
        x[_XR] = _orthonormal(R @ exp_so3(w * dt)).ravel()
        # F = I + E with E non-zero in the rows of δp, δv, δθ only: F P Fᵀ = P + EP + (EP)ᵀ + EPEᵀ
        E = np.zeros((9, NE))
        S = skew(Rf)
        E[0:3, 3:6] = dt * _I3
        E[0:3, 6:9] = -0.5 * dt * dt * S
        E[0:3, _BA] = -0.5 * dt * dt * R
        E[3:6, 6:9] = -dt * S
        E[3:6, _BA] = -dt * R
        E[6:9, _BG] = -dt * R
        EP = E @ P
        P = P.copy()
        P[0:9] += EP
        P[:, 0:9] += EP.T
        P[0:9, 0:9] += EP @ E.T
        q = self._q_diag.copy()
        st = book[_ST]
        for i in np.flatnonzero(st >= 0):
            q[_c(i)] = self._q_foot
            x[_XC.start + 3 * i + 2] -= sink[i] * dt
        P[np.diag_indices(NE)] += q
        return x, P

    def _trust(self, u: EstimatorInputs, book) -> np.ndarray:
        """Trust per foot: 0 swing, `uncertain_trust` uncertain, ramp to 1 in stance (stance time updated)."""
        c = self.config
        sched = np.asarray(u.contact_schedule, float) > 0.5
        share = (
            c.stance_force_fraction * c.robot_weight / max(1, int(sched.sum()))
        )  # 0 without a weight
        limit = (
            min(c.stance_force_threshold, share) if c.robot_weight > 0 else c.stance_force_threshold
        )
        force = np.asarray(u.foot_force_z, float) >= limit
        st = book[_ST]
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
        R = x[_XR].reshape(3, 3)
        RT = R.T
        w = imu[3:6] - x[_XBG]
        up_S = R[2]  # Rᵀ e_z
        st = book[_ST]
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
        Hv[:, :, 3:6] = _I3
        Hv[:, :, 6:9] = -skew(Rui)
        Hv[:, :, 24:27] = np.matmul(R, skew(s))
        y = np.empty(m)
        yv = -(x[_XV] + Rui)  # the contact point's velocity: 0, or sinking
        yv[:, 2] -= np.where(st[feet] >= 0, sink_rate[feet], 0.0)
        y[: 3 * nf] = yv.ravel()
        blocks = np.empty((nb, 3, 3))
        blocks[:nf] = (self._Rv + np.matmul(RJ, RJ.transpose(0, 2, 1)) * self._sqd2) / trust[feet][
            :, None, None
        ]
        owner = np.concatenate([feet, feet[conf]])
        if nc:
            fc = feet[conf]
            d = x[_XC].reshape(N_FEET, 3)[fc] - x[_XP]
            Hp = H[3 * nf :].reshape(nc, 3, NE)
            Hp[:, :, 0:3] = -RT
            Hp[:, :, 6:9] = np.matmul(RT, skew(d))
            cols = _C0 + 3 * fc[:, None] + np.arange(3)  # (nc, 3)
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
            book[_B["nis"]] = nis
            book[_B["rows"]] = float(y.size)
            book[_B["gate_streak"]] = (
                book[_B["gate_streak"]] + 1 if nis > self._gate[y.size - 1] or all_out else 0.0
            )
        elif all_out:
            book[_B["gate_streak"]] += 1
        if slipped.size:
            R = x[_XR].reshape(3, 3)
            for i in slipped:
                k = int(np.flatnonzero(feet == i)[0])
                self._anchor(x, P, i, R, s_c[k], R @ J[k])
                book[_SLIPPED][i] = 1.0
                st[i] = 0.0  # the trust ramps up again
            book[_B["slips"]] += slipped.size
        return x, P

    def _anchor(self, x, P, i, R, s_c, RJ) -> None:
        """Re-anchors foot i's contact point at c_i = p + R s_c (in place), its covariance from
        δc_i = δp − [R s_c]× δθ plus the kinematic noise."""
        Rs = R @ s_c
        x[_XC][3 * i : 3 * i + 3] = x[_XP] + Rs
        G = np.zeros((3, 9))  # over δp, δv, δθ
        G[:, 0:3] = _I3
        G[:, 6:9] = -skew(Rs)
        ci = _c(i)
        row = G @ P[0:9]
        P[ci, :] = row
        P[:, ci] = row.T
        P[ci, ci] = row[:, 0:9] @ G.T + self._Rp + RJ @ RJ.T * self._sq2

    @staticmethod
    def _inject(x, dx):
        x = x.copy()
        x[_XP] += dx[_P]
        x[_XV] += dx[_V]
        x[_XR] = _orthonormal(exp_so3(dx[_TH]) @ x[_XR].reshape(3, 3)).ravel()
        x[_XC] += dx[_C0 : _C0 + 3 * N_FEET]
        x[_XBA], x[_XBG] = x[_XBA] + dx[_BA], x[_XBG] + dx[_BG]
        return x

    def _bound_unobservable(self, P) -> None:
        c = self.config
        for axis in (0, 1):
            var = P[axis, axis]
            if var > c.max_xy_sigma**2:
                idx = [axis] + [_C0 + 3 * i + axis for i in range(N_FEET)]
                s = c.max_xy_sigma / math.sqrt(var)
                P[idx, :] *= s
                P[:, idx] *= s
        k = _TH.start + 2
        if P[k, k] > c.max_yaw_sigma**2:
            s = c.max_yaw_sigma / math.sqrt(P[k, k])
            P[k, :] *= s
            P[:, k] *= s

    def _check_divergence(self, P, book) -> None:
        c = self.config
        if book[_B["diverged"]]:
            return
        d = np.diag(P)
        if (
            d[_V].max() > c.divergence_velocity_sigma**2
            or d[_TH][:2].max() > c.divergence_attitude_sigma**2
        ):
            book[_B["diverged"]] = DIVERGED_COVARIANCE
        elif book[_B["gate_streak"]] >= c.divergence_ticks:
            book[_B["diverged"]] = DIVERGED_INNOVATION

    # ---- outputs ------------------------------------------------------------------------------
    def output(self, memory: np.ndarray) -> EstimatorOutput:
        """[q; v] of the base (Drake's floating-base layout), diag(P) and the status."""
        m = np.asarray(memory, float)
        x, book = m[_MX], m[_MB]
        R_WS = x[_XR].reshape(3, 3)
        R_WB = R_WS @ self.R_BS.T
        r_W = R_WB @ self.p_BS
        w_W = R_WS @ (book[_LAST_IMU][3:6] - x[_XBG])
        q = np.concatenate([wxyz_from_rotation(R_WB), x[_XP] - r_W, book[_LAST_Q]])
        v = np.concatenate([w_W, x[_XV] - skew(w_W) @ r_W, book[_LAST_QD]])
        status = book[_STATUS_FROM_BOOK]
        status[_FEET_IN_STANCE] = float(np.count_nonzero(book[_ST] >= 0))
        return EstimatorOutput(q, v, m[_MP][:: NE + 1].copy(), status)
