"""The state estimator's figures against the truth (issue 15), in every run with `!Filter`.

From the judged true state X and the estimate E (both (nq + nv, T), the same 400 Hz samples):

- estimator_velocity_rms_error_mps: RMS over time of |v̂_WB − v_WB| (the base's linear velocity);
- estimator_attitude_rms_error_deg: RMS of the roll and pitch errors (‖(Δroll, Δpitch)‖);
- estimator_height_rms_error_m: RMS of ẑ − z;
- estimator_drift_per_m: |Δp̂_xy − Δp_xy| at the end (displacements from the start) over the
  distance travelled (NaN when the base did not move); estimator_horizontal_drift_m, its
  numerator, and estimator_distance_m its denominator;
- estimator_yaw_drift_deg: |Δyaw(end) − Δyaw(start)|, Δyaw the estimate's yaw error.

Also the filter's own status at the end (`estimator_status` log, when given): rejected
samples, slips and the divergence reason.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RollPitchYaw

from alma.estimation.estimator_layout import DIVERGED_REASONS, STATUS


def _rpy(q_wxyz: np.ndarray) -> np.ndarray:
    """(T, 3) roll, pitch, yaw of (T, 4) quaternions."""
    return np.array([RollPitchYaw(Quaternion(q / np.linalg.norm(q))).vector() for q in q_wxyz])


def estimator_metrics(true_states: np.ndarray, estimates: np.ndarray) -> dict:
    """The figures above; states (nq + nv, T), Drake's floating-base layout (nq = 25 here)."""
    n = min(true_states.shape[1], estimates.shape[1])
    X, E = true_states[:, :n].T, estimates[:, :n].T
    nq = X.shape[1] - (X.shape[1] - 1) // 2  # nq = nv + 1 for a floating base with 1-DOF joints
    v_err = E[:, nq + 3 : nq + 6] - X[:, nq + 3 : nq + 6]
    d_rpy = (_rpy(E[:, 0:4]) - _rpy(X[:, 0:4]) + np.pi) % (2 * np.pi) - np.pi
    dist = float(np.sum(np.linalg.norm(np.diff(X[:, 4:6], axis=0), axis=1)))
    drift_xy = float(np.linalg.norm((E[-1, 4:6] - E[0, 4:6]) - (X[-1, 4:6] - X[0, 4:6])))
    return {
        "estimator_velocity_rms_error_mps": float(np.sqrt(np.mean(np.sum(v_err**2, axis=1)))),
        "estimator_attitude_rms_error_deg": float(
            np.degrees(np.sqrt(np.mean(np.sum(d_rpy[:, :2] ** 2, axis=1))))
        ),
        "estimator_height_rms_error_m": float(np.sqrt(np.mean((E[:, 6] - X[:, 6]) ** 2))),
        "estimator_drift_per_m": drift_xy / dist if dist > 1e-6 else float("nan"),
        "estimator_horizontal_drift_m": drift_xy,
        "estimator_distance_m": dist,
        "estimator_yaw_drift_deg": float(np.degrees(abs(d_rpy[-1, 2] - d_rpy[0, 2]))),
    }


def estimator_status_metrics(status: np.ndarray) -> dict:
    """The last `estimator_status` sample (STATUS layout, (size, T)) as named counts."""

    last = status[:, -1]
    out = {
        f"estimator_{name}": float(last[STATUS.index(name)])
        for name in ("imu_rejected", "encoder_rejected", "slips")
    }
    code = int(last[STATUS.index("diverged")])
    out["estimator_diverged"] = code
    out["estimator_diverged_reason"] = DIVERGED_REASONS.get(code, "unknown")
    return out
