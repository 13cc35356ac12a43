"""Run metrics, computed from the logged state and commanded torques (`alma.run` passes the
simulated true state when the sensing is noisy, and says which in `metrics_state`).

`metrics.json` is one flat JSON object. Keys every run writes:
sim_time_s, wall_time_s, real_time_factor, base_position_final, max_base_height_drift_m,
max_roll_rad, max_pitch_rad, max_torque_ratio, torque_limit_violations, joint_limit_violations,
max_joint_limit_excess_rad, nan_count, fell.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RollPitchYaw

from alma.robot.model import RobotModel


def base_roll_pitch(q_wxyz: np.ndarray) -> np.ndarray:
    """(T, 2) roll and pitch of the base from (4, T) quaternions, via Drake's rotation math."""
    out = np.zeros((q_wxyz.shape[1], 2))
    for k in range(q_wxyz.shape[1]):
        quat = q_wxyz[:, k]
        if not np.all(np.isfinite(quat)) or np.linalg.norm(quat) < 1e-9:
            out[k] = np.nan
            continue
        rpy = RollPitchYaw(Quaternion(quat / np.linalg.norm(quat)))
        out[k] = rpy.roll_angle(), rpy.pitch_angle()
    return out


def compute_metrics(
    model: RobotModel,
    times: np.ndarray,
    states: np.ndarray,
    torques: np.ndarray,
    wall_time_s: float,
    fall_height_fraction: float,
    fall_tilt_rad: float,
) -> dict:
    """states: (nq+nv, T); torques: (n_joints, T') commanded τ in joint order."""
    z = states[6]
    finite = np.isfinite(states).all(axis=0)
    nan_count = int((~np.isfinite(states)).sum() + (~np.isfinite(torques)).sum())
    rp = base_roll_pitch(states[0:4])
    ratio = np.abs(torques) / model.effort_limit[:, None] if torques.size else np.zeros((1, 1))
    sim_time = float(times[-1]) if len(times) else 0.0
    nominal = model.nominal_base_height
    fell = bool(
        (~finite).any()
        or np.nanmin(z) < fall_height_fraction * nominal
        or np.nanmax(np.abs(rp)) > fall_tilt_rad
    )
    # joint positions beyond their limits (the plant's limits are compliant: 1 mrad tolerance)
    q_j = states[7 : 7 + model.n_joints]
    excess = np.maximum(q_j - model.q_upper[:, None], model.q_lower[:, None] - q_j)
    excess = np.where(np.isfinite(excess), excess, 0.0)
    return {
        "sim_time_s": sim_time,
        "wall_time_s": float(wall_time_s),
        "real_time_factor": sim_time / wall_time_s if wall_time_s > 0 else None,
        "base_position_final": [float(x) for x in states[4:7, -1]],
        "max_base_height_drift_m": float(np.nanmax(np.abs(z - z[0]))),
        "max_roll_rad": float(np.nanmax(np.abs(rp[:, 0]))),
        "max_pitch_rad": float(np.nanmax(np.abs(rp[:, 1]))),
        "max_torque_ratio": float(np.nanmax(ratio)),
        "torque_limit_violations": int((ratio > 1 + 1e-9).sum()),
        "joint_limit_violations": int((excess > 1e-3).sum()),
        "max_joint_limit_excess_rad": float(max(excess.max(initial=0.0), 0.0)),
        "nan_count": nan_count,
        "fell": fell,
    }
