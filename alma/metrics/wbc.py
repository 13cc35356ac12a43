"""Metrics of whole-body-controlled runs: tracking errors against the logged references (without
reference inputs: the configuration the WBC holds, measured at its first tick; actual values
recomputed on the robot model from the judged state: the simulated truth whenever the simulator
has it, see `alma.metrics.state`) and the controller's counters.

Keys: com_rms_error_m (horizontal), torso_height_rms_error_m, torso_rms_error_rad,
gripper_rms_error_m, gripper_max_error_m, gripper_rms_error_rad, gripper_oscillation_m
(peak-to-peak about the trend over the last 2 s), gripper_max_error_per_second_m (the largest
gripper position error in each second of the run, from t = 0: a sag and its recovery),
qp_failures, fallback_ticks, fallback_engagements / fallback_first_s / fallback_first_reason
(when it engaged), wbc_solve_time_median_us, payload_mass_estimate_kg and
payload_com_estimate_m (m̂ and ĉ in G at the end of the run, from the WBC's `payload_estimate`
port; zeros with identification off), and with a grasped world-fixed object
wrench_tracking_rel_error (judged by the plant's weld reaction, not the controller). The torque
limits (clamp_ticks, ...) are `alma.metrics.state.torque_metrics`. Errors skip the first `settle_s`
(but the per-second profile).
"""

from __future__ import annotations

import numpy as np

from alma.common.so3 import quaternion_angle
from alma.control.references import hold_references
from alma.control.terms import DynamicsTerms
from alma.control.wbc_status import diagnostics_metrics
from alma.estimation.payload import PayloadEstimate
from alma.robot.model import load_robot_model

REFERENCES = (
    "com_ref",
    "torso_ref",
    "gripper_ref",
)  # the logs the tracking errors are judged against


def _rms(x) -> float:
    x = np.asarray(x, float)
    return float(np.sqrt(np.mean(x * x))) if x.size else 0.0


def oscillation(t: np.ndarray, p: np.ndarray) -> float:
    """Peak-to-peak of a position signal (T, 3) about its linear trend, worst axis."""
    if len(t) < 3:
        return 0.0
    trend = np.array([np.polyval(np.polyfit(t, p[:, i], 1), t) for i in range(p.shape[1])]).T
    return float(np.ptp(p - trend, axis=0).max())


def wrench_tracking_error(
    measured_log, reference_log, settle_s: float = 0.25, min_norm: float = 1.0
) -> float:
    """Worst, over the commanded phases, of the mean relative error ‖w_meas − w_ref‖/‖w_ref‖,
    skipping `settle_s` after each change of the reference and references below `min_norm`."""
    t, W = measured_log.sample_times(), measured_log.data()
    R = reference_log.data()
    n = min(W.shape[1], R.shape[1])
    change = np.r_[True, np.any(np.abs(np.diff(R[:, :n], axis=1)) > 1e-9, axis=0)]
    phase = np.cumsum(change)
    t_change = {p: t[np.argmax(phase == p)] for p in np.unique(phase)}
    worst = 0.0
    for p in np.unique(phase):
        ks = [k for k in np.nonzero(phase == p)[0] if t[k] >= t_change[p] + settle_s]
        if not ks or np.linalg.norm(R[:, ks[0]]) < min_norm:
            continue
        rel = [np.linalg.norm(W[:, k] - R[:, k]) / np.linalg.norm(R[:, k]) for k in ks]
        worst = max(worst, float(np.mean(rel)))
    return worst


def compute_wbc_metrics(built, context, settle_s: float = 0.5) -> dict:
    logs = built.logs
    out: dict = {}
    status = logs["status"].FindLog(context).data()
    if status.size:
        out["qp_failures"] = int(status[2, -1])
        out["fallback_ticks"] = int(status[3, -1])
        out["wbc_solve_time_median_us"] = (
            float(np.median(status[1, 1:]) * 1e6) if status.shape[1] > 1 else 0.0
        )
    if "diagnostics" in logs:  # the fallback's engagements, the speed spikes (wbc_status)
        d = logs["diagnostics"].FindLog(context).data()
        if d.size:
            out.update(diagnostics_metrics(d[:, -1], built.controller.config.abort_joint_speed))
    if "payload_estimate" in logs:  # (zeros with identification off)
        p = PayloadEstimate.from_vector(logs["payload_estimate"].FindLog(context).data()[:, -1])
        out["payload_mass_estimate_kg"], out["payload_com_estimate_m"] = p.mass, list(p.c_G)
    for name, log in logs.items():
        if name.startswith("grasp_wrench_") and "gripper_wrench_ref" in logs:
            out["wrench_tracking_rel_error"] = wrench_tracking_error(
                log.FindLog(context), logs["gripper_wrench_ref"].FindLog(context)
            )
    state_log = built.judged_state_log.FindLog(context)
    times, X = state_log.sample_times(), state_log.data()
    plant, _, model = load_robot_model()
    terms = DynamicsTerms(plant, model)
    if "com_ref" in logs:
        com_ref, torso_ref, grip_ref = (logs[k].FindLog(context).data() for k in REFERENCES)
    else:  # no reference inputs: the WBC holds what it measured at its first tick
        x0 = built.state_log.FindLog(context).data()[:, 0]
        hold = hold_references(
            terms.update(x0[: model.nq], x0[model.nq :]), model.legs
        ).port_vectors()
        com_ref, torso_ref, grip_ref = (np.tile(hold[k][:, None], X.shape[1]) for k in REFERENCES)
    mode = (
        logs["gripper_mode"].FindLog(context).data()[0]
        if "gripper_mode" in logs
        else np.zeros(grip_ref.shape[1])
    )
    n = min(X.shape[1], com_ref.shape[1], torso_ref.shape[1], grip_ref.shape[1])
    e_com, e_h, e_R, e_gp, e_gR, late_t, late_p = [], [], [], [], [], [], []
    per_second: dict[int, float] = {}
    for k in range(n):
        t = terms.update(X[: model.nq, k], X[model.nq :, k])
        if mode[k] < 0.5:
            second = int(times[k] + 1e-9)
            e = float(np.linalg.norm(grip_ref[0:3, k] - t.X_WG.translation()))
            per_second[second] = max(per_second.get(second, 0.0), e)
        if times[k] < settle_s:
            continue
        if times[k] >= times[n - 1] - 2.0:
            late_t.append(times[k])
            late_p.append(t.X_WG.translation())
        e_com.append(np.linalg.norm(com_ref[:2, k] - t.p_com[:2]))
        e_h.append(torso_ref[0, k] - t.p_WB[2])
        e_R.append(quaternion_angle(torso_ref[3:7, k], t.quat_WB))
        if mode[k] < 0.5:
            e_gp.append(np.linalg.norm(grip_ref[0:3, k] - t.X_WG.translation()))
            e_gR.append(quaternion_angle(grip_ref[3:7, k], t.quat_WG))
    out.update(
        com_rms_error_m=_rms(e_com),
        torso_height_rms_error_m=_rms(e_h),
        torso_rms_error_rad=_rms(e_R),
        gripper_rms_error_m=_rms(e_gp),
        gripper_max_error_m=float(max(e_gp)) if e_gp else 0.0,
        gripper_rms_error_rad=_rms(e_gR),
        gripper_oscillation_m=oscillation(np.array(late_t), np.array(late_p)),
        gripper_max_error_per_second_m=[per_second[s] for s in sorted(per_second)],
    )
    return out
