"""SO(3) and quaternion helpers, one copy each, over Drake's rotation math.

Quaternions are (w, x, y, z) arrays, Drake's order (`Quaternion(w, x, y, z)`, the floating-base
q_WB of `alma/robot/model.py`). Exp and Log are the exponential map of SO(3) and its inverse:

    Exp(θ) = rotation by |θ| about θ/|θ|,     Log(Exp(θ)) = θ  for |θ| < π.

`quaternion_error(q_des, q)` is Log(R_des Rᵀ) computed as q_des q⁻¹ (the WBC's orientation
error, world frame); `yaw_from_wxyz` is the heading of the rotated x axis.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis, Quaternion
from pydrake.math import RollPitchYaw, RotationMatrix


def exp_so3(rotation_vector) -> RotationMatrix:
    """Exp(θ): the rotation by |θ| about θ/|θ| (identity for θ = 0), via Drake's AngleAxis."""
    theta = np.asarray(rotation_vector, float)
    angle = float(np.linalg.norm(theta))
    if angle == 0.0:
        return RotationMatrix()
    return RotationMatrix(AngleAxis(angle, theta / angle))


def log_so3(R) -> np.ndarray:
    """Log(R): the rotation vector of a rotation matrix (Drake's AngleAxis); inverse of `exp_so3`."""
    aa = RotationMatrix(np.asarray(R, float)).ToAngleAxis()
    return aa.angle() * aa.axis()


def unit_quaternion(q_wxyz) -> Quaternion:
    """Drake's Quaternion of a (w, x, y, z) array, divided by its norm (no check: see
    `rotation_from_wxyz` for the checked version)."""
    q = np.asarray(q_wxyz, float)
    return Quaternion(q / np.linalg.norm(q))


def rotation_from_wxyz(q_wxyz) -> RotationMatrix:
    """A RotationMatrix from a (w, x, y, z) quaternion, normalised (raises for a zero or
    non-finite one)."""
    q = np.asarray(q_wxyz, float)
    n = float(np.linalg.norm(q))
    if not np.isfinite(n) or n < 1e-9:
        raise ValueError(f"not a rotation quaternion: {q}")
    return RotationMatrix(Quaternion(q / n))


def wxyz(R: RotationMatrix, previous=None) -> np.ndarray:
    """R as a unit quaternion (w, x, y, z), on the same hemisphere as `previous` when given
    (q and −q are the same rotation; keeping the sign makes a port signal continuous)."""
    q = R.ToQuaternion()
    out = np.array([q.w(), q.x(), q.y(), q.z()])
    if previous is not None and float(np.dot(out, previous)) < 0.0:
        out = -out
    return out


def quaternion_error(q_des_wxyz, quat: Quaternion) -> np.ndarray:
    """Log(R_des Rᵀ) (world frame) via q_des q⁻¹: the rotation vector taking R onto R_des."""
    aa = AngleAxis(unit_quaternion(q_des_wxyz).multiply(quat.inverse()))
    return aa.angle() * aa.axis()


def quaternion_angle(q_des_wxyz, quat: Quaternion) -> float:
    """|Log(R_des Rᵀ)|: the angle between two orientations (rad, in [0, π])."""
    return abs(AngleAxis(unit_quaternion(q_des_wxyz).multiply(quat.inverse())).angle())


def yaw_from_wxyz(q_wxyz) -> float:
    """Yaw from a quaternion (w, x, y, z): the heading of the rotated x axis in the world xy plane."""
    w, x, y, z = (float(v) for v in q_wxyz)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_rpy(q_wxyz) -> float:
    """The yaw of Drake's `RollPitchYaw` (Z-Y-X) of the normalised quaternion: the metrics' yaw.
    Equal to `yaw_from_wxyz` for a unit quaternion up to roundoff."""
    return RollPitchYaw(unit_quaternion(q_wxyz)).yaw_angle()


def yaw_from_matrix(M) -> float:
    """atan2(M₁₀, M₀₀): the heading of a rotation matrix's x axis (a rotation about z: its angle)."""
    return math.atan2(M[1, 0], M[0, 0])


# ---- plain-matrix forms (numpy arrays, no Drake objects): the state estimator's numerics, which
# the compiled filter (cpp/estimator) reproduces operation by operation ----------------------
_I3 = np.eye(3)
_SKEW = np.zeros((3, 9))  # vec([a]×) = a @ _SKEW (row-major vec)
_SKEW[0, [5, 7]] = [-1.0, 1.0]
_SKEW[1, [2, 6]] = [1.0, -1.0]
_SKEW[2, [1, 3]] = [-1.0, 1.0]


def skew(a) -> np.ndarray:
    """[a]× of a 3-vector, or the stack of them for an (n, 3) array."""
    a = np.asarray(a, float)
    return (a @ _SKEW).reshape(a.shape[:-1] + (3, 3))


def rodrigues(phi: np.ndarray) -> np.ndarray:
    """Exp(φ) = I + sin θ [u]× + (1 − cos θ) [u]×², θ = |φ|, as a 3×3 array (Rodrigues; second
    order below 1e-8 rad). The same rotation as `exp_so3`, by another sum of roundings."""
    t2 = float(phi @ phi)
    K = skew(phi)
    if t2 < 1e-16:
        return _I3 + K + 0.5 * (K @ K)
    t = math.sqrt(t2)
    return _I3 + (math.sin(t) / t) * K + ((1.0 - math.cos(t)) / t2) * (K @ K)


def matrix_from_wxyz(q) -> np.ndarray:
    """The 3×3 array of a (w, x, y, z) quaternion, normalised (unchecked)."""
    return RotationMatrix(unit_quaternion(q)).matrix()


def wxyz_from_matrix(R) -> np.ndarray:
    """A 3×3 rotation array as a unit quaternion (w, x, y, z) with w ≥ 0."""
    q = RotationMatrix(R).ToQuaternion().wxyz()
    return q if q[0] >= 0 else -q


def orthonormalize(R: np.ndarray) -> np.ndarray:
    """One Newton step of the polar decomposition, R (3I − RᵀR)/2: keeps R a rotation to
    rounding."""
    return R @ (1.5 * _I3 - 0.5 * (R.T @ R))
