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

**Measurements and contacts:** `stance_update` (the leg kinematics of the stance feet, the
contact trust, slips, soft ground).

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
from scipy.stats import chi2

from alma.common.so3 import matrix_from_wxyz, orthonormalize, rodrigues, skew, wxyz_from_matrix
from alma.estimation import filter_index as ix
from alma.estimation.estimator_layout import (
    DIVERGED_COVARIANCE,
    DIVERGED_INNOVATION,
    DIVERGED_NON_FINITE,
    MEMORY,
    N_FEET,
    NE,
    EstimatorConfig,
    EstimatorInputs,
    EstimatorOutput,
)
from alma.estimation.filter_index import I3
from alma.estimation.stance_update import StanceUpdate


class StateEstimator(StanceUpdate):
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
        q[ix.P], q[ix.V] = c.accel_noise_density**2 * dt**3 / 3.0, c.accel_noise_density**2 * dt
        q[ix.TH] = c.gyro_noise_density**2 * dt
        q[ix.BA], q[ix.BG] = c.accel_bias_walk**2 * dt, c.gyro_bias_walk**2 * dt
        self._q_diag, self._q_foot = q, c.foothold_walk**2 * dt
        self._Rv = np.diag(np.asarray(c.kinematic_velocity_sigma, float) ** 2)
        self._Rp = c.kinematic_position_sigma**2 * I3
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
        R_WB = matrix_from_wxyz(q0[0:4])
        R_WS = R_WB @ self.R_BS
        w_W = v0[0:3]
        m = np.zeros(MEMORY.size)
        x = m[ix.MX]
        x[ix.XP] = q0[4:7] + R_WB @ self.p_BS
        x[ix.XV] = v0[3:6] + np.cross(w_W, R_WB @ self.p_BS)
        x[ix.XR] = R_WS.ravel()
        m[ix.MP] = np.diag(self.initial_covariance_diagonal()).ravel()
        book = m[ix.MB]
        book[ix.ST] = -1.0
        book[ix.LAST_IMU] = np.concatenate([-(R_WS.T @ self.g), R_WS.T @ w_W])
        book[ix.LAST_Q] = q0[7:]
        book[ix.LAST_QD] = v0[6:]
        return m

    def initial_covariance_diagonal(self) -> np.ndarray:
        """diag(P₀) in δ's order."""
        c = self.config
        P = np.zeros(NE)
        P[ix.P], P[ix.V] = c.initial_position_sigma**2, c.initial_velocity_sigma**2
        P[ix.TH] = np.array([c.initial_roll_pitch_sigma] * 2 + [c.initial_yaw_sigma]) ** 2
        P[ix.C0 : ix.C0 + 3 * N_FEET] = c.max_xy_sigma**2  # unanchored: replaced at touchdown
        b0 = c.initial_bias_scale * np.array([c.imu.accel_turn_on_bias, c.imu.gyro_turn_on_bias])
        P[ix.BA.start :] = np.repeat(b0**2, 3)
        return P

    @staticmethod
    def unpack(memory: np.ndarray):
        """(x, P, book) copies out of a memory vector."""
        m = np.array(memory, float)
        return m[ix.MX], m[ix.MP].reshape(NE, NE), m[ix.MB]

    @staticmethod
    def pack(x: np.ndarray, P: np.ndarray, book: np.ndarray) -> np.ndarray:
        return np.concatenate([x, P.ravel(), book])

    # ---- one tick ---------------------------------------------------------------------------
    def step(self, memory: np.ndarray, u: EstimatorInputs) -> tuple[np.ndarray, EstimatorOutput]:
        """One 400 Hz tick: predict with the IMU, update with the stance feet."""
        x0, P0, book = self.unpack(memory)
        book[ix.B["ticks"]] += 1
        imu = np.asarray(u.imu, float)
        imu_ok = imu.shape == (6,) and bool(np.isfinite(imu).all())
        book[ix.B["imu_rejected_now"]] = 0.0 if imu_ok else 1.0
        if imu_ok:
            book[ix.LAST_IMU] = imu
        else:
            book[ix.B["imu_rejected"]] += 1
            imu = book[ix.LAST_IMU].copy()
        enc_ok = bool(
            np.isfinite(u.joint_positions).all()
            and np.isfinite(u.joint_velocities).all()
            and np.isfinite(u.foot_positions).all()
            and np.isfinite(u.foot_jacobians).all()
            and np.isfinite(u.foot_rotational_jacobians).all()
        )
        book[ix.B["encoder_rejected_now"]] = 0.0 if enc_ok else 1.0
        if enc_ok:
            book[ix.LAST_Q] = u.joint_positions
            book[ix.LAST_QD] = u.joint_velocities
        else:
            book[ix.B["encoder_rejected"]] += 1
        # the memory holds the estimate at the previous tick's time (the initial one at tick 0's):
        # predict over the interval this IMU sample ends, then update with this tick's kinematics
        c = self.config
        sink = c.ground_sink_rate + c.ground_compliance * np.maximum(u.foot_force_z, 0.0)
        if c.ground_settling_time > 0:  # (τ: the stance time the last tick stored)
            sink = sink * np.exp(-np.maximum(book[ix.ST], 0.0) / c.ground_settling_time)
        x, P = (
            (x0.copy(), P0.copy())
            if book[ix.B["ticks"]] == 1
            else self._predict(x0, P0, imu, book, sink)
        )
        book[ix.SLIPPED] = 0.0
        book[ix.B["nis"]] = book[ix.B["rows"]] = 0.0
        if enc_ok:
            x, P = self._contacts_and_update(x, P, imu, u, book, sink)
        else:
            st = book[ix.ST]
            st[st >= 0] += self.dt
        self._bound_unobservable(P)
        if not (np.isfinite(x).all() and np.isfinite(P).all()):
            x, P = x0, P0  # keep the last finite state
            book[ix.B["diverged"]] = book[ix.B["diverged"]] or DIVERGED_NON_FINITE
        self._check_divergence(P, book)
        memory = self.pack(x, P, book)
        return memory, self.output(memory)

    def _predict(self, x, P, imu, book, sink):
        dt, g = self.dt, self.g
        x = x.copy()
        R = x[ix.XR].reshape(3, 3)
        f = imu[0:3] - x[ix.XBA]
        w = imu[3:6] - x[ix.XBG]
        Rf = R @ f
        a = Rf + g
        x[ix.XP] += x[ix.XV] * dt + 0.5 * a * dt * dt
        x[ix.XV] += a * dt
        x[ix.XR] = orthonormalize(R @ rodrigues(w * dt)).ravel()
        # F = I + E with E non-zero in the rows of δp, δv, δθ only: F P Fᵀ = P + EP + (EP)ᵀ + EPEᵀ
        E = np.zeros((9, NE))
        S = skew(Rf)
        E[0:3, 3:6] = dt * I3
        E[0:3, 6:9] = -0.5 * dt * dt * S
        E[0:3, ix.BA] = -0.5 * dt * dt * R
        E[3:6, 6:9] = -dt * S
        E[3:6, ix.BA] = -dt * R
        E[6:9, ix.BG] = -dt * R
        EP = E @ P
        P = P.copy()
        P[0:9] += EP
        P[:, 0:9] += EP.T
        P[0:9, 0:9] += EP @ E.T
        q = self._q_diag.copy()
        st = book[ix.ST]
        for i in np.flatnonzero(st >= 0):
            q[ix.foot(i)] = self._q_foot
            x[ix.XC.start + 3 * i + 2] -= sink[i] * dt
        P[np.diag_indices(NE)] += q
        return x, P

    @staticmethod
    def _inject(x, dx):
        x = x.copy()
        x[ix.XP] += dx[ix.P]
        x[ix.XV] += dx[ix.V]
        x[ix.XR] = orthonormalize(rodrigues(dx[ix.TH]) @ x[ix.XR].reshape(3, 3)).ravel()
        x[ix.XC] += dx[ix.C0 : ix.C0 + 3 * N_FEET]
        x[ix.XBA], x[ix.XBG] = x[ix.XBA] + dx[ix.BA], x[ix.XBG] + dx[ix.BG]
        return x

    def _bound_unobservable(self, P) -> None:
        c = self.config
        for axis in (0, 1):
            var = P[axis, axis]
            if var > c.max_xy_sigma**2:
                idx = [axis] + [ix.C0 + 3 * i + axis for i in range(N_FEET)]
                s = c.max_xy_sigma / math.sqrt(var)
                P[idx, :] *= s
                P[:, idx] *= s
        k = ix.TH.start + 2
        if P[k, k] > c.max_yaw_sigma**2:
            s = c.max_yaw_sigma / math.sqrt(P[k, k])
            P[k, :] *= s
            P[:, k] *= s

    def _check_divergence(self, P, book) -> None:
        c = self.config
        if book[ix.B["diverged"]]:
            return
        d = np.diag(P)
        if (
            d[ix.V].max() > c.divergence_velocity_sigma**2
            or d[ix.TH][:2].max() > c.divergence_attitude_sigma**2
        ):
            book[ix.B["diverged"]] = DIVERGED_COVARIANCE
        elif book[ix.B["gate_streak"]] >= c.divergence_ticks:
            book[ix.B["diverged"]] = DIVERGED_INNOVATION

    # ---- outputs ------------------------------------------------------------------------------
    def output(self, memory: np.ndarray) -> EstimatorOutput:
        """[q; v] of the base (Drake's floating-base layout), diag(P) and the status."""
        m = np.asarray(memory, float)
        x, book = m[ix.MX], m[ix.MB]
        R_WS = x[ix.XR].reshape(3, 3)
        R_WB = R_WS @ self.R_BS.T
        r_W = R_WB @ self.p_BS
        w_W = R_WS @ (book[ix.LAST_IMU][3:6] - x[ix.XBG])
        q = np.concatenate([wxyz_from_matrix(R_WB), x[ix.XP] - r_W, book[ix.LAST_Q]])
        v = np.concatenate([w_W, x[ix.XV] - skew(w_W) @ r_W, book[ix.LAST_QD]])
        status = book[ix.STATUS_FROM_BOOK]
        status[ix.FEET_IN_STANCE] = float(np.count_nonzero(book[ix.ST] >= 0))
        return EstimatorOutput(q, v, m[ix.MP][:: NE + 1].copy(), status)
