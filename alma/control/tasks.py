"""The tasks of Table I, each a value (A, b, C, d) over ξ = [u̇; λ], built per tick.

A builder returns `Rows` (a task's rows, unchecked and cheap); `stack_level` turns the tasks
of one priority level into one checked `hqp.Task` with per-row weights, which is what the
solver sees anyway (a level's tasks are stacked).

ξ has n_u = 24 accelerations, then λ: 3-D forces of the stance feet (in `legs` order), then
the gripper's 6-D wrench [moment; force] when it is in contact. `Layout` says where.
Motion tasks use PD feedback ẍ_ref = ẍ_des + K_d(ẋ_des − ẋ) + K_p(x_des − x); orientation
errors are rotation vectors log(R_des R_ᵀ) (Drake's AngleAxis).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis, Quaternion

from alma.control.hqp_task import Task
from alma.control.references import GRIPPER_WRENCH, WbcReferences
from alma.control.terms import Terms
from alma.control.wbc_config import TaskGains, Wbc


class Rows(NamedTuple):
    """One task's rows: equalities A ξ = b and/or inequalities C ξ ≤ d, weight ω."""

    name: str
    A: np.ndarray | None = None
    b: np.ndarray | None = None
    C: np.ndarray | None = None
    d: np.ndarray | None = None
    weight: float = 1.0


@dataclass
class StackedLevel:
    """A level's tasks stacked into one `Task`; `spans` maps task name -> (eq rows, ineq rows)."""

    task: Task
    spans: dict


def stack_level(rows: list[Rows], n: int) -> StackedLevel:
    eqA, eqb, inC, ind, w_eq, w_in, spans = [], [], [], [], [], [], {}
    ie = ii = 0
    for r in rows:
        me = 0 if r.A is None else r.A.shape[0]
        mi = 0 if r.C is None else r.C.shape[0]
        if me:
            eqA.append(r.A), eqb.append(r.b), w_eq.append(np.full(me, r.weight))
        if mi:
            inC.append(r.C), ind.append(r.d), w_in.append(np.full(mi, r.weight))
        spans[r.name] = (slice(ie, ie + me), slice(ii, ii + mi))
        ie, ii = ie + me, ii + mi
    name = "+".join(r.name for r in rows)
    kwargs = {}
    if eqA:
        kwargs.update(A=np.vstack(eqA), b=np.concatenate(eqb))
    if inC:
        kwargs.update(C=np.vstack(inC), d=np.concatenate(ind))
    weights = np.concatenate(w_eq + w_in) if (w_eq or w_in) else np.ones(0)
    kwargs["weight"] = 1.0 if np.all(weights == 1.0) else weights
    return StackedLevel(Task(name, **kwargs), spans)


@dataclass(frozen=True)
class Layout:
    """Where each block of ξ lives, for one contact configuration."""

    n_u: int
    stance: tuple[str, ...]  # stance legs, in λ order
    gripper_contact: bool

    @property
    def n_lambda(self) -> int:
        return 3 * len(self.stance) + (6 if self.gripper_contact else 0)

    @property
    def n(self) -> int:
        return self.n_u + self.n_lambda

    def foot(self, leg: str) -> slice:
        i = self.n_u + 3 * self.stance.index(leg)
        return slice(i, i + 3)

    @property
    def gripper(self) -> slice:
        i = self.n_u + 3 * len(self.stance)
        return slice(i, i + 6)


def floor_singular_values(J: np.ndarray, cols: np.ndarray, sigma_min: float) -> np.ndarray:
    """Sec. IV-C: the limb block J[:, cols] with its singular values floored at σ_min."""
    return floor_limb_jacobians([J], [cols], sigma_min)[0][0]


def floor_limb_jacobians(Js: list, cols: list, sigma_min: float) -> list:
    """Sec. IV-C for several limbs: [(J', P, S)] with the limb block of J' = U max(Σ, σ_min) Vᵀ.

    P = U diag(σ/σ') Uᵀ scales a task's feedback along the floored directions: there the
    limb cannot move the end effector, and an unscaled error would demand joint accelerations
    ~ e/σ_min along them. S = (rows, weights): the floored directions' right singular vectors
    (in the limb's joint coordinates) with weights 1 − σ/σ_min, for `singularity_damping`.
    P and S are None where nothing was floored.
    The SVD runs batched, and is skipped when a Cholesky factorization of BᵀB − σ_min² I
    succeeds, which proves σ_min(B) > σ_floor (3x cheaper than the SVD).
    """
    out = [(J, None, None) for J in Js]
    if sigma_min <= 0:
        return out
    by_shape: dict[tuple, list[int]] = {}
    for i, (J, c) in enumerate(zip(Js, cols)):
        by_shape.setdefault((J.shape[0], len(c)), []).append(i)
    for (rows, n), idx in by_shape.items():
        blocks = np.stack([Js[i][:, cols[i]] for i in idx])
        if rows >= n:
            gram = np.matmul(blocks.transpose(0, 2, 1), blocks) - sigma_min**2 * np.eye(n)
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
                out[i] = (J, (U[k] * (s[k] / floored)) @ U[k].T, (Vt[k][low], 1.0 - s[k][low] / sigma_min))
    return out


def _scaled(P, a: np.ndarray) -> np.ndarray:
    return a if P is None else P @ a


def support_jacobian(t: Terms, L: Layout) -> np.ndarray:
    """J_s: stacked contact Jacobians of the stance feet (and the gripper in contact)."""
    rows = [t.J_feet[leg] for leg in L.stance]
    if L.gripper_contact:
        rows.append(t.J_G)
    return np.vstack(rows) if rows else np.zeros((0, L.n_u))


def _gain(values, n: int) -> np.ndarray | float:
    """A task's gain: a scalar (broadcast over rows) or one value per row."""
    if len(values) == 1:
        return float(values[0])
    if len(values) != n:
        raise ValueError(f"a gain has {len(values)} values for a task of {n} rows")
    return np.asarray(values, float)


def pd(gains: TaskGains, e: np.ndarray, de: np.ndarray, a_des: np.ndarray) -> np.ndarray:
    """ẍ_ref = ẍ_des + K_d ė + K_p e."""
    n = e.size
    return a_des + _gain(gains.kd, n) * de + _gain(gains.kp, n) * e


def rotation_error(quat_des: np.ndarray, quat: Quaternion) -> np.ndarray:
    """Rotation vector of R_des Rᵀ (world frame), via q_des q⁻¹: the SO(3) error."""
    q = np.asarray(quat_des, float)
    aa = AngleAxis(Quaternion(q / np.sqrt(q @ q)).multiply(quat.inverse()))
    return aa.angle() * aa.axis()


def _motion(L: Layout, J: np.ndarray, rhs: np.ndarray, name: str, weight: float) -> Rows:
    A = np.zeros((J.shape[0], L.n))
    A[:, : L.n_u] = J
    return Rows(name, A=A, b=rhs, weight=weight)


# ---- priority 1 ---------------------------------------------------------------------------


def eom(t: Terms, L: Layout, J_s: np.ndarray) -> Rows:
    """The 6 unactuated rows: M_b u̇ − J_s,bᵀ λ = −h_b."""
    A = np.hstack([t.M[:6], -J_s[:, :6].T])
    return Rows("eom", A=A, b=-t.h[:6])


def torque_limits(t: Terms, L: Layout, J_s: np.ndarray, tau_max: np.ndarray) -> Rows:
    """−τ_max ≤ M_j u̇ + h_j − J_s,jᵀ λ ≤ τ_max."""
    T = np.hstack([t.M[6:], -J_s[:, 6:].T])
    return Rows("torque_limits", C=np.vstack([T, -T]),
                d=np.concatenate([tau_max - t.h[6:], tau_max + t.h[6:]]))


def friction_cone(L: Layout, mu: float, f_min: float, inner: bool) -> Rows | None:
    """Per stance foot, with normal z: |f_x|, |f_y| ≤ μ' f_z (pyramid), f_z ≥ f_min."""
    if not L.stance:
        return None
    C, d = _friction_rows(L, mu / np.sqrt(2.0) if inner else mu, f_min)
    return Rows("friction_cone", C=C, d=d)


@lru_cache(maxsize=64)
def _friction_rows(L: Layout, m: float, f_min: float) -> tuple[np.ndarray, np.ndarray]:
    """Constant per contact layout (read-only: the stacking copies them)."""
    face = np.array([[1, 0, -m], [-1, 0, -m], [0, 1, -m], [0, -1, -m], [0, 0, -1.0]])
    C = np.zeros((5 * len(L.stance), L.n))
    d = np.zeros(5 * len(L.stance))
    for i, leg in enumerate(L.stance):
        C[5 * i : 5 * i + 5, L.foot(leg)] = face
        d[5 * i + 4] = -f_min
    C.flags.writeable = d.flags.writeable = False
    return C, d


@lru_cache(maxsize=64)
def _selection(L: Layout, cols: tuple[int, ...]) -> np.ndarray:
    """Rows e_cᵀ over ξ for the u̇ columns `cols` (constant per layout; read-only)."""
    A = np.zeros((len(cols), L.n))
    A[np.arange(len(cols)), list(cols)] = 1.0
    A.flags.writeable = False
    return A


def no_contact_motion(t: Terms, L: Layout, J_limb: dict) -> Rows | None:
    """J_c u̇ = −J̇_c u for the stance feet (and the gripper in contact); J_c floored (IV-C)."""
    J_rows, rhs = [], []
    for leg in L.stance:
        J_rows.append(J_limb[leg][0])
        rhs.append(-t.Jdu_feet[leg])
    if L.gripper_contact:
        J_rows.append(J_limb["arm"][0])
        rhs.append(-t.Jdu_G)
    if not J_rows:
        return None
    return _motion(L, np.vstack(J_rows), np.concatenate(rhs), "no_contact_motion", 1.0)


# ---- priority 2 ---------------------------------------------------------------------------


def com_xy(t: Terms, L: Layout, r: WbcReferences, g: TaskGains) -> Rows:
    a = pd(g, (r.com.p - t.p_com)[:2], (r.com.v - t.v_com)[:2], r.com.a[:2])
    return _motion(L, t.J_com[:2], a - t.Jdu_com[:2], "com_xy", g.weight)


def torso_height(t: Terms, L: Layout, r: WbcReferences, g: TaskGains) -> Rows:
    """v_WB,z is a generalized velocity (u[5]): J = e_5ᵀ, J̇ = 0."""
    a = pd(g, np.array([r.height[0] - t.p_WB[2]]), np.array([r.height[1] - t.u[5]]), r.height[2:3])
    return Rows("torso_height", A=_selection(L, (5,)), b=a, weight=g.weight)


def torso_orientation(t: Terms, L: Layout, r: WbcReferences, g: TaskGains) -> Rows:
    """ω_WB (world) is u[0:3]: J = [I 0], J̇ = 0."""
    a = pd(g, rotation_error(r.torso.quat, t.quat_WB), r.torso.w - t.u[:3], r.torso.dw)
    return Rows("torso_orientation", A=_selection(L, (0, 1, 2)), b=a, weight=g.weight)


def swing_foot(t: Terms, L: Layout, r: WbcReferences, g: TaskGains, legs, J_limb: dict) -> Rows | None:
    J_rows, rhs = [], []
    for i, leg in enumerate(legs):
        if leg in L.stance:
            continue
        ref = r.feet[i]
        # The velocity through the floored Jacobian: damping also acts along singular directions.
        J, P, _ = J_limb[leg]
        a = pd(g, ref.p - t.p_feet[leg], ref.v - J @ t.u, ref.a)
        J_rows.append(J)
        rhs.append(_scaled(P, a) - t.Jdu_feet[leg])
    if not J_rows:
        return None
    return _motion(L, np.vstack(J_rows), np.concatenate(rhs), "swing_foot", g.weight)


def torso_adaptation(t: Terms, L: Layout, g: TaskGains, cfg: Wbc) -> Rows:
    """Eq. (3): shoulder velocity k_p r̂_SG mapped to base ω_x, ω_y; ω_z = c ω_x (frame B).

    ᴮω_des solves ᴮω × ᴮr_BS = ᴮv_S,des in the least-squares sense (the pseudo-inverse of
    the skew matrix, with the sign that makes the shoulder move towards the gripper), then
    ω_z is replaced by c·ω_x. Task: J_Br u̇ = k_d(ω_des − ω) with J_Br = R_WBᵀ [I 0] (J̇_Br u = 0).
    """
    R = t.R_WB
    r_SG = R.T @ (t.X_WG.translation() - t.p_WS)
    r_BS = R.T @ (t.p_WS - t.p_WB)
    v_des = float(g.kp[0]) * r_SG / max(np.sqrt(r_SG @ r_SG), 1e-9)
    # pinv(−S(r)) v = (r × v)/|r|²: the minimum-norm ω with ω × r = v (v's part ⊥ r).
    r, v = r_BS, v_des
    w = np.array([r[1] * v[2] - r[2] * v[1], r[2] * v[0] - r[0] * v[2], r[0] * v[1] - r[1] * v[0]]) / (r @ r)
    w_des = np.array([w[0], w[1], cfg.adaptation_yaw_ratio * w[0]])
    w_B = R.T @ t.u[:3]
    J = np.zeros((3, L.n_u))
    J[:, :3] = R.T
    return _motion(L, J, _gain(g.kd, 3) * (w_des - w_B), "torso_adaptation", g.weight)


def gripper_motion(t: Terms, L: Layout, r: WbcReferences, g: TaskGains, J_limb: dict) -> Rows:
    """Eq. (2): [J_G 0] ξ = ẍ_ref − J̇_G u, rows [angular; linear]."""
    e = np.concatenate([rotation_error(r.gripper_R.quat, t.quat_WG),
                        r.gripper_p.p - t.X_WG.translation()])
    # The velocity through the floored Jacobian: damping also acts along singular directions.
    J, P, _ = J_limb["arm"]
    de = np.concatenate([r.gripper_R.w, r.gripper_p.v]) - J @ t.u
    a = pd(g, e, de, np.concatenate([r.gripper_R.dw, r.gripper_p.a]))
    return _motion(L, J, _scaled(P, a) - t.Jdu_G, "gripper_motion", g.weight)


def gripper_wrench(L: Layout, r: WbcReferences, g: TaskGains) -> Rows | None:
    """[0 S_G] ξ = w_ref (only with the gripper in contact)."""
    if not L.gripper_contact:
        return None
    A = _selection(L, tuple(range(L.gripper.start, L.gripper.stop)))
    return Rows("gripper_wrench", A=A, b=r.gripper_wrench, weight=g.weight)


def singularity_damping(t: Terms, L: Layout, g: TaskGains, J_limb: dict, limb_cols: dict) -> Rows | None:
    """Along a singular limb's floored directions v_i (IV-C): w_i v_iᵀ u̇_limb = −w_i K_d v_iᵀ u_limb,
    w_i = 1 − σ_i/σ_min. There the end-effector tasks barely see joint motion, so without it
    nothing damps the limb. No rows (no task) away from singularities."""
    rows, rhs = [], []
    for limb, (_, _, S) in J_limb.items():
        if S is None or (limb != "arm" and limb in L.stance):
            continue
        V, w = S
        cols = limb_cols[limb]
        A = np.zeros((len(w), L.n))
        A[:, cols] = w[:, None] * V
        rows.append(A)
        rhs.append(-_gain(g.kd, 1) * w * (V @ t.u[cols]))
    if not rows:
        return None
    return Rows("singularity_damping", A=np.vstack(rows), b=np.concatenate(rhs), weight=g.weight)


def joint_damping(t: Terms, L: Layout, g: TaskGains, q_nominal: np.ndarray, limb_cols: dict) -> Rows | None:
    """u̇_j = K_p (q_j,0 − q_j) − K_d q̇_j on the free limbs (arm, swing legs): a weak posture
    damper (not in Table I). Stance legs are left out: the body's motion moves them."""
    cols = [limb_cols["arm"]] + [limb_cols[leg] for leg in limb_cols if leg != "arm" and leg not in L.stance]
    cols = np.concatenate(cols)
    j = cols - 6
    a = pd(g, q_nominal[j] - t.q[7:][j], -t.u[cols], 0.0)
    return Rows("joint_damping", A=_selection(L, tuple(int(c) for c in cols)), b=a, weight=g.weight)


# ---- priority 3 ---------------------------------------------------------------------------


def contact_wrench_min(L: Layout, g: TaskGains) -> Rows | None:
    if L.n_lambda == 0:
        return None
    A = _selection(L, tuple(range(L.n_u, L.n)))
    return Rows("contact_wrench_min", A=A, b=np.zeros(L.n_lambda), weight=g.weight)


def build_tasks(name: str, t: Terms, L: Layout, r: WbcReferences, cfg: Wbc, ctx) -> Rows | None:
    """One task by name, or None when it does not apply this tick (e.g. no swing leg)."""
    g = cfg.gains.get(name, TaskGains())
    # A commanded wrench needs the gripper in contact; without it the pose is tracked.
    wrench_mode = r.gripper_mode == GRIPPER_WRENCH and L.gripper_contact
    if name == "eom":
        return eom(t, L, ctx.J_s)
    if name == "torque_limits":
        return torque_limits(t, L, ctx.J_s, ctx.tau_max)
    if name == "friction_cone":
        return friction_cone(L, cfg.friction_coefficient, cfg.min_normal_force, cfg.inner_pyramid)
    if name == "no_contact_motion":
        return no_contact_motion(t, L, ctx.J_limb)
    if name == "com_xy":
        return com_xy(t, L, r, g)
    if name == "torso_height":
        return torso_height(t, L, r, g)
    if name == "torso_orientation":
        return torso_orientation(t, L, r, g)
    if name == "swing_foot":
        return swing_foot(t, L, r, g, ctx.legs, ctx.J_limb)
    if name == "torso_adaptation":
        return torso_adaptation(t, L, g, cfg) if cfg.torso_adaptation else None
    if name == "gripper_motion":
        return None if wrench_mode else gripper_motion(t, L, r, g, ctx.J_limb)
    if name == "gripper_wrench":
        return gripper_wrench(L, r, g) if wrench_mode else None
    if name == "contact_wrench_min":
        return contact_wrench_min(L, g)
    if name == "singularity_damping":
        return singularity_damping(t, L, g, ctx.J_limb, ctx.limb_cols)
    if name == "joint_damping":
        return joint_damping(t, L, g, ctx.q_nominal, ctx.limb_cols)
    raise ValueError(f"unknown task {name!r}")
