"""The tasks of Table I, each a named block of rows (A, b, C, d) over ξ = [u̇; λ].

ξ has n_u = 24 accelerations, then λ: 3-D forces of the stance feet (in `legs` order), then
the gripper's 6-D wrench [moment; force] when it is in contact. `Layout` says where.
Motion tasks use PD feedback ẍ_ref = ẍ_des + K_d(ẋ_des − ẋ) + K_p(x_des − x); orientation
errors are rotation vectors log(R_des Rᵀ) (Drake's AngleAxis).

A task is a `TaskSpec`: how many equality / inequality rows it has for a contact structure
(`rows`), its constant entries (`init`, once per structure) and its per-tick entries (`fill`,
written in place into its rows of the level's matrices). `alma.control.assembly` lays the
tasks of each priority level out in preallocated arrays, so a tick writes numbers and
allocates almost nothing.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis, Quaternion

from alma.control.references import GRIPPER_WRENCH, WbcReferences
from alma.control.task_types import (  # noqa: F401 - the types, re-exported for the callers
    Layout,
    Limb,
    Structure,
    TaskContext,
    TaskSpec,
    Tick,
    View,
)
from alma.control.terms import Terms
from alma.control.wbc_config import TaskGains, Wbc


def floor_singular_values(J: np.ndarray, cols: np.ndarray, sigma_min: float) -> np.ndarray:
    """Sec. IV-C: the limb block J[:, cols] with its singular values floored at σ_min."""
    return floor_limb_jacobians([J], [cols], sigma_min)[0][0]


def floor_limb_jacobians(Js: list, cols: list, sigma_min: float) -> list:
    """Sec. IV-C for several limbs: [Limb(J', P, S)] with the limb block of J' = U max(Σ, σ_min) Vᵀ.

    P = U diag(σ/σ') Uᵀ scales a task's feedback along the floored directions: there the
    limb cannot move the end effector, and an unscaled error would demand joint accelerations
    ~ e/σ_min along them. S = (rows, weights): the floored directions' right singular vectors
    (in the limb's joint coordinates) with weights 1 − σ/σ_min, for `singularity_damping`.
    P and S are None where nothing was floored.
    The SVD runs batched, and is skipped when a Cholesky factorization of BᵀB − σ_min² I
    succeeds, which proves σ_min(B) > σ_min (3x cheaper than the SVD).
    """
    out = [Limb(J, None, None) for J in Js]
    if sigma_min <= 0:
        return out
    by_shape: dict[tuple, list[int]] = {}
    for i, (J, c) in enumerate(zip(Js, cols)):
        by_shape.setdefault((J.shape[0], len(c)), []).append(i)
    for (rows, n), idx in by_shape.items():
        blocks = np.stack([Js[i][:, cols[i]] for i in idx])
        if rows >= n:
            gram = np.matmul(blocks.transpose(0, 2, 1), blocks)
            gram -= sigma_min**2 * np.eye(n)
            try:
                np.linalg.cholesky(gram)
                continue
            except np.linalg.LinAlgError:
                pass
        U, s, Vt = np.linalg.svd(blocks, full_matrices=False)
        for k, i in enumerate(idx):
            low = s[k] < sigma_min
            if low.any():
                floored = np.maximum(s[k], sigma_min)
                J = Js[i].copy()
                J[:, cols[i]] = (U[k] * floored) @ Vt[k]
                out[i] = Limb(
                    J, (U[k] * (s[k] / floored)) @ U[k].T, (Vt[k][low], 1.0 - s[k][low] / sigma_min)
                )
    return out


def support_jacobian(t: Terms, L: Layout) -> np.ndarray:
    """J_s: stacked contact Jacobians of the stance feet (and the gripper in contact)."""
    if not L.gripper_contact and L.stance == t.legs:
        return t.J_feet_all
    J_feet = t.J_feet
    rows = [J_feet[leg] for leg in L.stance]
    if L.gripper_contact:
        rows.append(t.J_G)
    return np.vstack(rows) if rows else np.zeros((0, L.n_u))


def gain(values, n: int) -> np.ndarray | float:
    """A task's gain: a scalar (broadcast over rows) or one value per row."""
    if len(values) == 1:
        return float(values[0])
    if len(values) != n:
        raise ValueError(f"a gain has {len(values)} values for a task of {n} rows")
    return np.asarray(values, float)


def rotation_error(quat_des: np.ndarray, quat: Quaternion) -> np.ndarray:
    """Rotation vector of R_des Rᵀ (world frame), via q_des q⁻¹: the SO(3) error."""
    q = np.asarray(quat_des, float)
    aa = AngleAxis(Quaternion(q / np.sqrt(q @ q)).multiply(quat.inverse()))
    return aa.angle() * aa.axis()


def _scaled(P, a: np.ndarray) -> np.ndarray:
    return a if P is None else P @ a


def _select(v: View, c: TaskContext, cols) -> None:
    """Rows e_cᵀ over ξ for the columns `cols` (a constant task matrix)."""
    v.A[np.arange(len(cols)), list(cols)] = 1.0


def _n_joints(limb_cols: dict) -> int:
    return sum(len(cols) for cols in limb_cols.values())


# ---- priority 1 ---------------------------------------------------------------------------


def _eom(v: View, k: Tick, c: TaskContext) -> None:
    """The 6 unactuated rows: M_b u̇ − J_s,bᵀ λ = −h_b."""
    n_u = c.n_u
    v.A[:, :n_u] = k.t.M[:6]
    v.A[:, n_u:] = k.J_s[:, :6].T
    v.A[:, n_u:] *= -1.0
    np.negative(k.t.h[:6], out=v.b)


def _torque_limits(v: View, k: Tick, c: TaskContext) -> None:
    """−τ_max ≤ M_j u̇ + h_j − J_s,jᵀ λ ≤ τ_max (upper rows, then lower rows)."""
    n_u, nj = c.n_u, k.tau_max.shape[0]
    T = v.C[:nj]
    T[:, :n_u] = k.t.M[6:]
    T[:, n_u:] = k.J_s[:, 6:].T
    T[:, n_u:] *= -1.0
    np.negative(T, out=v.C[nj:])
    h_j = k.t.h[6:]
    np.subtract(k.tau_max, h_j, out=v.d[:nj])
    np.add(k.tau_max, h_j, out=v.d[nj:])


def _joint_speed_init(v: View, S: Structure, c: TaskContext) -> None:
    """The rows ±e_jᵀ over the joints' accelerations (upper rows, then lower rows)."""
    nj = c.n_u - 6
    v.C[np.arange(nj), 6 + np.arange(nj)] = 1.0
    v.C[nj + np.arange(nj), 6 + np.arange(nj)] = -1.0


def _joint_speed_limits(v: View, k: Tick, c: TaskContext) -> None:
    """|q̇_j + q̈_j Δt| ≤ v_max,j (Δt the control period), as ±q̈_j ≤ (v_max,j ∓ q̇_j)/Δt: the
    speed one period ahead within the bound (a joint already beyond it is braked back)."""
    nj = c.n_u - 6
    rate = k.cfg.rate_hz
    u_j = k.t.u[6:]
    np.subtract(k.v_max, u_j, out=v.d[:nj])
    np.add(k.v_max, u_j, out=v.d[nj:])
    np.multiply(v.d, rate, out=v.d)


def _friction_init(v: View, S: Structure, c: TaskContext) -> None:
    """Per stance foot, with normal z: |f_x|, |f_y| ≤ μ' f_z (pyramid), f_z ≥ f_min."""
    mu = c.mu
    face = np.array([[1, 0, -mu], [-1, 0, -mu], [0, 1, -mu], [0, -1, -mu], [0, 0, -1.0]])
    for i, leg in enumerate(S.L.stance):
        v.C[5 * i : 5 * i + 5, S.L.foot(leg)] = face
        v.d[5 * i + 4] = -c.f_min


def _no_contact_motion(v: View, k: Tick, c: TaskContext) -> None:
    """J_c u̇ = −J̇_c u for the stance feet (and the gripper in contact); J_c floored (IV-C)."""
    n_u, t = c.n_u, k.t
    for row, i in enumerate(c.S.stance_idx):
        v.A[3 * row : 3 * row + 3, :n_u] = k.limbs[i].J
        np.negative(t.Jdu_feet_all[3 * i : 3 * i + 3], out=v.b[3 * row : 3 * row + 3])
    if c.S.L.gripper_contact:
        v.A[-6:, :n_u] = k.limbs[-1].J
        np.negative(t.Jdu_G, out=v.b[-6:])


# ---- priority 2 ---------------------------------------------------------------------------


def _com_xy(v: View, k: Tick, c: TaskContext) -> None:
    t, ref = k.t, k.r.com
    v.A[:, : c.n_u] = t.J_com[:2]
    v.b[:] = (
        ref.a[:2]
        + c.kd * (ref.v[:2] - t.v_com[:2])
        + c.kp * (ref.p[:2] - t.p_com[:2])
        - t.Jdu_com[:2]
    )


def _torso_height(v: View, k: Tick, c: TaskContext) -> None:
    """v_WB,z is a generalized velocity (u[5]): J = e_5ᵀ, J̇ = 0."""
    t, h = k.t, k.r.height
    v.b[0] = h[2] + c.kd * (h[1] - t.u[5]) + c.kp * (h[0] - t.p_WB[2])


def _torso_orientation(v: View, k: Tick, c: TaskContext) -> None:
    """ω_WB (world) is u[0:3]: J = [I 0], J̇ = 0."""
    t, ref = k.t, k.r.torso
    v.b[:] = ref.dw + c.kd * (ref.w - t.u[:3]) + c.kp * rotation_error(ref.quat, t.quat_WB)


def _swing_foot(v: View, k: Tick, c: TaskContext) -> None:
    t, n_u = k.t, c.n_u
    for row, i in enumerate(c.S.swing):
        ref = k.r.feet[i]
        # The velocity through the floored Jacobian: damping also acts along singular directions.
        J, P, _ = k.limbs[i]
        a = ref.a + c.kd * (ref.v - J @ t.u) + c.kp * (ref.p - t.p_feet_all[i])
        v.A[3 * row : 3 * row + 3, :n_u] = J
        v.b[3 * row : 3 * row + 3] = _scaled(P, a) - t.Jdu_feet_all[3 * i : 3 * i + 3]


def _torso_adaptation(v: View, k: Tick, c: TaskContext) -> None:
    """Eq. (3): shoulder velocity k_p r̂_SG mapped to base ω_x, ω_y; ω_z = c ω_x (frame B).

    ᴮω_des solves ᴮω × ᴮr_BS = ᴮv_S,des in the least-squares sense (the pseudo-inverse of
    the skew matrix, with the sign that makes the shoulder move towards the gripper). Its own
    ω_z is kept by default: for r_BS = (x_S, 0, z_S) it is c·ω_x with c = −x_S/z_S, the yaw that
    moves the shoulder sideways as the roll does (the paper's "identical relation"; a fixed
    c > 0 turns the base away from the target for a shoulder ahead of and above B). A given
    `adaptation_yaw_ratio` c replaces it by c·ω_x. Task: J_Br u̇ = k_d(ω_des − ω) with
    J_Br = R_WBᵀ [I 0] (J̇_Br u = 0).
    """
    t = k.t
    R = t.R_WB
    r_SG = R.T @ (t.X_WG.translation() - t.p_WS)
    r = R.T @ (t.p_WS - t.p_WB)  # r_BS
    v_des = c.kp * r_SG / max(np.sqrt(r_SG @ r_SG), 1e-9)
    # pinv(−S(r)) v = (r × v)/|r|²: the minimum-norm ω with ω × r = v (v's part ⊥ r).
    w = np.cross(r, v_des) / (r @ r)
    c_z = k.cfg.adaptation_yaw_ratio
    w_des = w if c_z is None else np.array([w[0], w[1], c_z * w[0]])
    v.A[:, :3] = R.T
    v.b[:] = c.kd * (w_des - R.T @ t.u[:3])


def _gripper_motion(v: View, k: Tick, c: TaskContext) -> None:
    """Eq. (2): [J_G 0] ξ = ẍ_ref − J̇_G u, rows [angular; linear]."""
    t, r = k.t, k.r
    J, P, _ = k.limbs[-1]
    e = np.concatenate(
        [rotation_error(r.gripper_R.quat, t.quat_WG), r.gripper_p.p - t.X_WG.translation()]
    )
    # The velocity through the floored Jacobian: damping also acts along singular directions.
    de = np.concatenate([r.gripper_R.w, r.gripper_p.v]) - J @ t.u
    a = np.concatenate([r.gripper_R.dw, r.gripper_p.a]) + c.kd * de + c.kp * e
    if k.arm_yield > 0.0:  # rung b: the reference relaxed toward the gripper (`wbc_ladder`)
        y = yield_fraction(e, k.cfg)
        if y > 0.0:
            ff = np.concatenate([r.gripper_R.dw, r.gripper_p.a])
            a -= y * (ff + c.kd * np.concatenate([r.gripper_R.w, r.gripper_p.v]) + c.kp * e)
    v.A[:, : c.n_u] = J
    v.b[:] = _scaled(P, a) - t.Jdu_G


def yield_fraction(e: np.ndarray, cfg: Wbc) -> float:
    """Rung b's y for the gripper error e = [rotation; position]: the least y ∈ [0, 1) with
    (1 − y)|e_p| ≤ arm_yield_error_m and (1 − y)|e_r| ≤ arm_yield_error_rad."""
    n_r, n_p = float(np.sqrt(e[:3] @ e[:3])), float(np.sqrt(e[3:] @ e[3:]))
    y = 0.0
    if n_p > cfg.arm_yield_error_m:
        y = 1.0 - cfg.arm_yield_error_m / n_p
    if n_r > cfg.arm_yield_error_rad:
        y = max(y, 1.0 - cfg.arm_yield_error_rad / n_r)
    return y


def _gripper_wrench_init(v: View, S: Structure, c: TaskContext) -> None:
    _select(v, c, range(S.L.gripper.start, S.L.gripper.stop))


def _gripper_wrench(v: View, k: Tick, c: TaskContext) -> None:
    """[0 S_G] ξ = w_ref (only with the gripper in contact)."""
    v.b[:] = k.r.gripper_wrench


def _damped_limbs(S: Structure) -> list[int]:
    """Limbs (index into legs..., arm) whose floored directions get singularity damping."""
    n_legs = len(S.legs)
    return [
        i for i, nf in enumerate(S.floored) if nf and (i == n_legs or S.legs[i] not in S.L.stance)
    ]


def _singularity_damping(v: View, k: Tick, c: TaskContext) -> None:
    """Along a singular limb's floored directions v_i (IV-C): w_i v_iᵀ u̇_limb = −w_i K_d v_iᵀ u_limb,
    w_i = 1 − σ_i/σ_min. There the end-effector tasks barely see joint motion, so without it
    nothing damps the limb. No rows (no task) away from singularities."""
    row = 0
    names = list(c.S.legs) + ["arm"]
    for i in _damped_limbs(c.S):
        V, w = k.limbs[i].S
        cols = c.limb_cols[names[i]]
        m = len(w)
        v.A[row : row + m] = 0.0
        v.A[row : row + m, cols] = w[:, None] * V
        v.b[row : row + m] = -c.kd * w * (V @ k.t.u[cols])
        row += m


def _free_cols(S: Structure, limb_cols: dict) -> np.ndarray:
    """u columns of the free limbs (arm, swing legs). Stance legs are left out: the body's
    motion moves them."""
    cols = [limb_cols["arm"]] + [limb_cols[leg] for leg in S.legs if leg not in S.L.stance]
    return np.concatenate(cols)


def _joint_damping_init(v: View, S: Structure, c: TaskContext) -> None:
    _select(v, c, _free_cols(S, c.limb_cols))


def _joint_damping(v: View, k: Tick, c: TaskContext) -> None:
    """u̇_j = K_p (q_j,0 − q_j) − K_d q̇_j on the free limbs: a weak posture damper (not in
    Table I)."""
    cols = c.free_cols
    j = cols - 6
    v.b[:] = c.kp * (k.q_nominal[j] - k.t.q[7:][j]) - c.kd * k.t.u[cols]


# ---- priority 3 ---------------------------------------------------------------------------


def _contact_wrench_min_init(v: View, S: Structure, c: TaskContext) -> None:
    _select(v, c, range(S.L.n_u, S.L.n))


def _nothing(v: View, k: Tick, c: TaskContext) -> None:
    """A task with constant rows only."""


def _rows_if(cond: bool, me: int = 0, mi: int = 0) -> tuple[int, int]:
    return (me, mi) if cond else (0, 0)


SPECS: dict[str, TaskSpec] = {
    s.name: s
    for s in (
        TaskSpec("eom", lambda S, lc: (6, 0), _eom),
        TaskSpec("torque_limits", lambda S, lc: (0, 2 * _n_joints(lc)), _torque_limits),
        TaskSpec(
            "joint_speed_limits",
            lambda S, lc: (0, 2 * _n_joints(lc)),
            _joint_speed_limits,
            _joint_speed_init,
        ),
        TaskSpec(
            "friction_cone",
            lambda S, lc: _rows_if(bool(S.L.stance), 0, 5 * len(S.L.stance)),
            _nothing,
            _friction_init,
        ),
        TaskSpec(
            "no_contact_motion",
            lambda S, lc: (3 * len(S.L.stance) + 6 * S.L.gripper_contact, 0),
            _no_contact_motion,
        ),
        TaskSpec("com_xy", lambda S, lc: (2, 0), _com_xy),
        TaskSpec(
            "torso_height", lambda S, lc: (1, 0), _torso_height, lambda v, S, c: _select(v, c, (5,))
        ),
        TaskSpec(
            "torso_orientation",
            lambda S, lc: (3, 0),
            _torso_orientation,
            lambda v, S, c: _select(v, c, (0, 1, 2)),
        ),
        TaskSpec("swing_foot", lambda S, lc: (3 * len(S.swing), 0), _swing_foot),
        TaskSpec("torso_adaptation", lambda S, lc: _rows_if(S.adaptation, 3), _torso_adaptation),
        TaskSpec("gripper_motion", lambda S, lc: _rows_if(not S.wrench_mode, 6), _gripper_motion),
        TaskSpec(
            "gripper_wrench",
            lambda S, lc: _rows_if(S.wrench_mode, 6),
            _gripper_wrench,
            _gripper_wrench_init,
        ),
        TaskSpec(
            "singularity_damping",
            lambda S, lc: (sum(S.floored[i] for i in _damped_limbs(S)), 0),
            _singularity_damping,
        ),
        TaskSpec(
            "joint_damping",
            lambda S, lc: (len(_free_cols(S, lc)), 0),
            _joint_damping,
            _joint_damping_init,
        ),
        TaskSpec(
            "contact_wrench_min",
            lambda S, lc: (S.L.n_lambda, 0),
            _nothing,
            _contact_wrench_min_init,
        ),
    )
}


def task_context(name: str, S: Structure, cfg: Wbc, limb_cols: dict, rows: int) -> TaskContext:
    """The resolved gains of one task for one structure (and friction's μ', f_min)."""
    g = cfg.gains.get(name, TaskGains())
    mu = cfg.friction_coefficient / np.sqrt(2.0) if cfg.inner_pyramid else cfg.friction_coefficient
    # rows one gain vector spans: a swing foot's 3 (the same for every swing leg)
    n = {"swing_foot": 3, "torso_adaptation": 3, "singularity_damping": 1}.get(name, max(rows, 1))
    kp = float(g.kp[0]) if name == "torso_adaptation" else gain(g.kp, n)
    kd = gain(g.kd, n)
    return TaskContext(
        S,
        g,
        kp,
        kd,
        limb_cols,
        S.L.n_u,
        float(mu),
        _free_cols(S, limb_cols),
        float(cfg.min_normal_force),
    )


def wrench_mode(r: WbcReferences, L: Layout) -> bool:
    """A commanded wrench needs the gripper in contact; without it the pose is tracked."""
    return r.gripper_mode == GRIPPER_WRENCH and L.gripper_contact
