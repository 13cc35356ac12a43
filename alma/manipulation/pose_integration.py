"""Pose math of the gripper motion references (Section III-A of the paper), over numpy and Drake math.

A reference is a pose X_FG = (p, R) of the gripper frame G in a frame F — the inertial frame I
(Drake's world W) or the base frame B — with a twist w = [ω; v] and an acceleration [ω̇; v̇], all
expressed in F: ω is G's angular velocity relative to F and v the velocity of G's origin
relative to F (the layout of the WBC's `gripper_ref` port, `alma/control/references.py`).

The paper's update from a twist command w over one control period Δt,

    p_{k+1} = p_k ⊞ Δt·w:   p ← p + Δt v   (vector addition),   R ← Exp(Δt ω) R   (SO(3)),

uses the exponential map of SO(3) through Drake's `AngleAxis`; ω is expressed in F, so the
increment multiplies from the left. For a constant w this is exact: Exp(aω) Exp(bω) = Exp((a+b)ω).

`to_world` / `from_world` re-express a reference between B and I given the base pose X_WB and
twist V_WB = [ω_WB; v_WB] (Drake's floating-base velocity: both in W, v at B's origin). The base
acceleration is not measured: accelerations are converted as if it were zero (the Coriolis and
centripetal terms of the base's rotation are kept).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis, Quaternion
from pydrake.math import RigidTransform, RotationMatrix

FRAME_I, FRAME_B = 0, 1
FRAME_NAMES = {"I": FRAME_I, "B": FRAME_B}


def frame_index(frame: str | int) -> int:
    """'I' / 'B' (or 0 / 1) -> FRAME_I / FRAME_B; raises on anything else."""
    if isinstance(frame, str):
        if frame not in FRAME_NAMES:
            raise ValueError(f"reference frame must be 'I' (inertial) or 'B' (base), got {frame!r}")
        return FRAME_NAMES[frame]
    if frame not in (FRAME_I, FRAME_B):
        raise ValueError(f"reference frame must be {FRAME_I} (I) or {FRAME_B} (B), got {frame!r}")
    return int(frame)


@dataclass
class MotionReference:
    """X_FG with its twist [ω; v] and acceleration [ω̇; v̇], all expressed in F."""

    X: RigidTransform
    V: np.ndarray  # (6,)
    A: np.ndarray  # (6,)

    @classmethod
    def still(cls, X: RigidTransform) -> MotionReference:
        return cls(X, np.zeros(6), np.zeros(6))


def exp_so3(rotation_vector) -> RotationMatrix:
    """Exp(θ): the rotation by |θ| about θ/|θ| (identity for θ = 0), via Drake's AngleAxis."""
    theta = np.asarray(rotation_vector, float)
    angle = float(np.linalg.norm(theta))
    if angle == 0.0:
        return RotationMatrix()
    return RotationMatrix(AngleAxis(angle, theta / angle))


def rotation_log(R) -> np.ndarray:
    """Log(R): the rotation vector of a rotation matrix (Drake's AngleAxis); inverse of `exp_so3`."""
    aa = RotationMatrix(np.asarray(R, float)).ToAngleAxis()
    return aa.angle() * aa.axis()


def pose_log(X: RigidTransform) -> np.ndarray:
    """[Log(R); p] of X (a pose error or offset as a 6-vector)."""
    return np.concatenate([rotation_log(X.rotation().matrix()), X.translation()])


def pose_exp(e) -> RigidTransform:
    """The inverse of `pose_log`: (Exp(e[:3]), e[3:])."""
    e = np.asarray(e, float)
    return RigidTransform(exp_so3(e[:3]), e[3:6])


def box_plus(X: RigidTransform, w, dt: float) -> RigidTransform:
    """X ⊞ Δt·w = (p + Δt v, Exp(Δt ω) R) for a twist w = [ω; v] expressed in X's parent frame."""
    w = np.asarray(w, float)
    if w.shape != (6,):
        raise ValueError(f"twist must have 6 entries [ω; v], got shape {w.shape}")
    return RigidTransform(exp_so3(dt * w[:3]) @ X.rotation(), X.translation() + dt * w[3:])


def quat_wxyz(R: RotationMatrix, previous=None) -> np.ndarray:
    """R as a unit quaternion (w, x, y, z), on the same hemisphere as `previous` when given
    (q and −q are the same rotation; keeping the sign makes the port signal continuous)."""
    q = R.ToQuaternion()
    out = np.array([q.w(), q.x(), q.y(), q.z()])
    if previous is not None and float(np.dot(out, previous)) < 0.0:
        out = -out
    return out


def rotation_from_wxyz(q) -> RotationMatrix:
    """A RotationMatrix from a (w, x, y, z) quaternion, normalised (raises for a zero or non-finite one)."""
    q = np.asarray(q, float)
    n = float(np.linalg.norm(q))
    if not np.isfinite(n) or n < 1e-9:
        raise ValueError(f"not a rotation quaternion: {q}")
    return RotationMatrix(Quaternion(q / n))


def pose_from_vector(x) -> RigidTransform:
    """[p (3); q wxyz (4)] -> RigidTransform."""
    x = np.asarray(x, float)
    return RigidTransform(rotation_from_wxyz(x[3:7]), x[0:3])


def pose_vector(X: RigidTransform, previous_quat=None) -> np.ndarray:
    """RigidTransform -> [p (3); q wxyz (4)]."""
    return np.concatenate([X.translation(), quat_wxyz(X.rotation(), previous_quat)])


def base_pose_and_twist(q: np.ndarray, v: np.ndarray) -> tuple[RigidTransform, np.ndarray]:
    """(X_WB, V_WB = [ω_WB; v_WB]) from the robot's q = [q_WB wxyz; p_WB; q_j] and
    v = [ω_WB; v_WB; q̇_j] (Drake's floating-base layout, see `alma/robot/model.py`)."""
    return RigidTransform(rotation_from_wxyz(q[0:4]), np.asarray(q[4:7], float)), np.asarray(
        v[0:6], float
    ).copy()


def to_world(ref_B: MotionReference, X_WB: RigidTransform, V_WB) -> MotionReference:
    """A reference of G relative to B, expressed in B, as the same motion in the world W:

    X_WG = X_WB X_BG
    ω_WG = ω_WB + R_WB ω_BG,   v_WG = v_WB + ω_WB × r + R_WB v_BG      (r = p_WG − p_WB)
    ω̇_WG = R_WB ω̇_BG + ω_WB × R_WB ω_BG
    v̇_WG = R_WB v̇_BG + 2 ω_WB × R_WB v_BG + ω_WB × (ω_WB × r)       (base acceleration taken 0)
    """
    R = X_WB.rotation().matrix()
    w_B, v_B = np.asarray(V_WB[:3], float), np.asarray(V_WB[3:6], float)
    X = X_WB @ ref_B.X
    r = X.translation() - X_WB.translation()
    w_rel, v_rel = R @ ref_B.V[:3], R @ ref_B.V[3:]
    V = np.concatenate([w_B + w_rel, v_B + np.cross(w_B, r) + v_rel])
    A = np.concatenate(
        [
            R @ ref_B.A[:3] + np.cross(w_B, w_rel),
            R @ ref_B.A[3:] + 2 * np.cross(w_B, v_rel) + np.cross(w_B, np.cross(w_B, r)),
        ]
    )
    return MotionReference(X, V, A)


def from_world(ref_W: MotionReference, X_WB: RigidTransform, V_WB) -> MotionReference:
    """The inverse of `to_world`: a world reference as G's motion relative to B, expressed in B."""
    R = X_WB.rotation().matrix()
    w_B, v_B = np.asarray(V_WB[:3], float), np.asarray(V_WB[3:6], float)
    X = X_WB.inverse() @ ref_W.X
    r = ref_W.X.translation() - X_WB.translation()
    w_rel = ref_W.V[:3] - w_B
    v_rel = ref_W.V[3:] - v_B - np.cross(w_B, r)
    dw_rel = ref_W.A[:3] - np.cross(w_B, w_rel)
    dv_rel = ref_W.A[3:] - 2 * np.cross(w_B, v_rel) - np.cross(w_B, np.cross(w_B, r))
    return MotionReference(
        X, np.concatenate([R.T @ w_rel, R.T @ v_rel]), np.concatenate([R.T @ dw_rel, R.T @ dv_rel])
    )


def change_frame(
    ref: MotionReference, src: int, dst: int, X_WB: RigidTransform, V_WB
) -> MotionReference:
    """`ref` expressed in frame `src` re-expressed in `dst` (FRAME_I / FRAME_B): the same motion
    of G in the world at this instant, so switching frames causes no jump in the commanded pose."""
    if src == dst:
        return ref
    return to_world(ref, X_WB, V_WB) if src == FRAME_B else from_world(ref, X_WB, V_WB)


REFERENCE_SIZE = 19  # the WBC's `gripper_ref` layout: p (3), q wxyz (4), [ω; v] (6), [ω̇; v̇] (6)


def reference_vector(ref: MotionReference, previous_quat=None) -> np.ndarray:
    """A reference as the 19-vector of the WBC's `gripper_ref` port."""
    return np.concatenate([pose_vector(ref.X, previous_quat), ref.V, ref.A])


def reference_from_vector(x) -> MotionReference:
    """The inverse of `reference_vector`."""
    x = np.asarray(x, float)
    if x.shape != (REFERENCE_SIZE,):
        raise ValueError(
            f"a gripper reference vector has {REFERENCE_SIZE} entries, got shape {x.shape}"
        )
    return MotionReference(pose_from_vector(x[0:7]), x[7:13].copy(), x[13:19].copy())
