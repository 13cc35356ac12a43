"""Run metrics, computed from the logged state and torques.

`metrics.json` is one flat JSON object. Keys every run writes:
sim_time_s, wall_time_s, real_time_factor, base_position_final, max_base_height_drift_m,
max_roll_rad, max_pitch_rad, joint_limit_violations, max_joint_limit_excess_rad, joint_speed_limit_violations,
max_joint_speed_ratio, nan_count, fell,
and the torques (`torque_metrics`): max_torque_demand_ratio, clamp_ticks, clamped_joint_ticks,
clamp_longest_ticks (the controller's τ_d before its clamp, from its `torque_demand` port), and
max_applied_torque_ratio, applied_torque_limit_violations (the clamped τ the station got).

Which state: `alma.run` passes the simulated robot's true state whenever the simulator has it
(`sim_true_state`; with noiseless sensing the estimate is that state), the estimate only on the
LCM backend. `metrics_state` ("true" or "estimated") names the state every state-derived metric of
the run used, here and in `metrics_wbc`, `metrics_locomotion` and `metrics_manipulation`; the
estimate's own error against the truth is reported apart (`estimate_error_metrics`, keys
`estimate_*`).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RollPitchYaw

from alma.metrics.manipulation import gripper_positions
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


# A joint is clamped when |τ_d| > τ_max (1 + CLAMP_TOLERANCE) + CLAMP_TOLERANCE: the WBC's
# torque-limit task lets τ_d sit on its limit up to the solver's tolerance (`wbc.py` counts alike).
CLAMP_TOLERANCE = 1e-6


def _longest_run(flags: np.ndarray) -> int:
    """Longest run of consecutive True entries."""
    best = run = 0
    for f in flags:
        run = run + 1 if f else 0
        best = max(best, run)
    return best


def torque_metrics(
    model: RobotModel, applied: np.ndarray, demand: np.ndarray | None = None
) -> dict:
    """Torque limits judged before the clamp: `demand` (n_joints, T) is τ_d as the controller
    computed it (None: a controller that does not clamp, the applied τ is its demand), `applied`
    the τ the station got.

    max_torque_demand_ratio: max |τ_d| / τ_max; clamp_ticks: controller ticks with a joint over
    its limit (CLAMP_TOLERANCE), clamped_joint_ticks: (tick, joint) pairs over it,
    clamp_longest_ticks: the longest run of consecutive clamp ticks (the campaign judges clamping
    that lasts); max_applied_torque_ratio, applied_torque_limit_violations: the same of the
    applied τ, which a clamping controller keeps ≤ 1 (they would show a controller that stopped
    clamping, e.g. `torque_clamp: false`)."""
    limit = model.effort_limit[:, None]
    demand = applied if demand is None else demand

    def ratio(tau):
        return np.abs(tau) / limit if tau.size else np.zeros((len(limit), 0))

    over = np.abs(demand) > limit * (1 + CLAMP_TOLERANCE) + CLAMP_TOLERANCE
    ticks = over.any(axis=0)
    r_applied = ratio(applied)
    return {
        "max_torque_demand_ratio": float(np.nanmax(ratio(demand), initial=0.0)),
        "clamp_ticks": int(ticks.sum()),
        "clamped_joint_ticks": int(over.sum()),
        "clamp_longest_ticks": _longest_run(ticks),
        "max_applied_torque_ratio": float(np.nanmax(r_applied, initial=0.0)),
        "applied_torque_limit_violations": int((r_applied > 1 + 1e-9).sum()),
    }


def joint_speed_metrics(model: RobotModel, states: np.ndarray) -> dict:
    """The description's joint velocity limits v_lim on the state samples (nq+nv, T):
    joint_speed_limit_violations, the (sample, joint) pairs with |q̇_j| > v_lim,j, and
    max_joint_speed_ratio, max |q̇_j| / v_lim,j (non-finite samples left out)."""
    qd = states[model.nq + model.joint_v_indices]
    ratio = np.abs(qd) / np.asarray(model.v_limit, float)[:, None]
    ratio = np.where(np.isfinite(ratio), ratio, 0.0)
    return {
        "joint_speed_limit_violations": int((ratio > 1.0).sum()),
        "max_joint_speed_ratio": float(ratio.max(initial=0.0)),
    }


def compute_metrics(
    model: RobotModel,
    times: np.ndarray,
    states: np.ndarray,
    torques: np.ndarray,
    wall_time_s: float,
    fall_height_fraction: float,
    fall_tilt_rad: float,
    demands: np.ndarray | None = None,
) -> dict:
    """states: (nq+nv, T); torques: (n_joints, T') applied τ in joint order; demands: the same
    before the controller's clamp (`torque_metrics`)."""
    z = states[6]
    finite = np.isfinite(states).all(axis=0)
    nan_count = int((~np.isfinite(states)).sum() + (~np.isfinite(torques)).sum())
    rp = base_roll_pitch(states[0:4])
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
    out = {
        "sim_time_s": sim_time,
        "wall_time_s": float(wall_time_s),
        "real_time_factor": sim_time / wall_time_s if wall_time_s > 0 else None,
        "base_position_final": [float(x) for x in states[4:7, -1]],
        "max_base_height_drift_m": float(np.nanmax(np.abs(z - z[0]))),
        "max_roll_rad": float(np.nanmax(np.abs(rp[:, 0]))),
        "max_pitch_rad": float(np.nanmax(np.abs(rp[:, 1]))),
        "joint_limit_violations": int((excess > 1e-3).sum()),
        "max_joint_limit_excess_rad": float(max(excess.max(initial=0.0), 0.0)),
        **joint_speed_metrics(model, states),
        "nan_count": nan_count,
        "fell": fell,
    }
    out.update(torque_metrics(model, torques, demands))
    return out


def estimate_error_metrics(
    model: RobotModel, true_states: np.ndarray, estimates: np.ndarray
) -> dict:
    """The estimate's own error against the truth (both (nq+nv, T), the same samples), apart from
    the run's metrics: estimate_base_position_error_max_m, estimate_base_angle_error_max_rad
    (the angle of q̂_WB q_WB⁻¹), estimate_joint_position_error_max_rad,
    estimate_velocity_error_rms (over every generalized velocity) and
    estimate_gripper_position_error_max_m / _rms_m (|r̂_IG − r_IG| by forward kinematics)."""
    n = min(true_states.shape[1], estimates.shape[1])
    x, y = true_states[:, :n], estimates[:, :n]
    nq = model.nq
    norms = np.linalg.norm(x[0:4], axis=0) * np.linalg.norm(y[0:4], axis=0)
    cos_half = np.abs(np.sum(x[0:4] * y[0:4], axis=0)) / norms  # |q̂·q| = cos(angle / 2)
    dp_G = np.linalg.norm(gripper_positions(y) - gripper_positions(x), axis=1)
    return {
        "estimate_base_position_error_max_m": float(
            np.nanmax(np.linalg.norm(y[4:7] - x[4:7], axis=0))
        ),
        "estimate_base_angle_error_max_rad": float(
            np.nanmax(2.0 * np.arccos(np.clip(cos_half, 0.0, 1.0)))
        ),
        "estimate_joint_position_error_max_rad": float(np.nanmax(np.abs(y[7:nq] - x[7:nq]))),
        "estimate_velocity_error_rms": float(np.sqrt(np.nanmean((y[nq:] - x[nq:]) ** 2))),
        "estimate_gripper_position_error_max_m": float(np.nanmax(dp_G)),
        "estimate_gripper_position_error_rms_m": float(np.sqrt(np.nanmean(dp_G**2))),
    }
