"""Metrics of locomotion runs: commanded vs achieved base velocity per command segment.

For each segment of the scenario's command schedule (skipping `settle_s` after each change,
and cut to a whole number of cycles of the segment's gait, so that a periodic sway — a pace's
+-4 cm — does not bias the mean), the achieved mean base velocity in the base-yaw frame (vx, vy)
and yaw rate is compared with the command. Keys: velocity_segments (list of {t0, t1, commanded, achieved}),
velocity_tracking_rms_error (m/s over vx, vy; rad/s separately as yaw_rate_tracking_rms_error),
`velocity_rms_error` (the same number under the name the issue asks for), distance_travelled_m
(path length of the base in x-y).

Flight: from the logged state, the foot contact spheres' clearance above the ground (z = 0) by
forward kinematics. A sample is *in flight* when every foot is more than FLIGHT_CLEARANCE_M
above the ground (no contact is then possible); flight_fraction is the fraction of the run's
time in flight, flight_phases the number of such intervals lasting at least
FLIGHT_MIN_DURATION_S, flight_mean_duration_s their mean duration.
"""

from __future__ import annotations

import math

import numpy as np

from alma.common.so3 import yaw_rpy
from alma.planning.config import resolve_gait_parameters
from alma.planning.gait import DEFAULT_GAIT_PARAMETERS
from alma.robot.model import load_robot_model

FLIGHT_CLEARANCE_M = 1e-3
FLIGHT_MIN_DURATION_S = 0.01


def foot_clearance(states: np.ndarray) -> np.ndarray:
    """(n_legs, T) height of each foot sphere's lowest point above z = 0 [m]."""
    plant, _, model = load_robot_model()
    ctx = plant.CreateDefaultContext()
    frames = [plant.GetFrameByName(model.foot_frames[leg]) for leg in model.legs]
    p_F = np.asarray(model.foot_sphere_center, float).reshape(3, 1)
    W = plant.world_frame()
    out = np.empty((len(frames), states.shape[1]))
    for k in range(states.shape[1]):
        q = states[: plant.num_positions(), k]
        if not np.all(np.isfinite(q)):
            out[:, k] = np.nan
            continue
        plant.SetPositions(ctx, q)
        for i, frame in enumerate(frames):
            out[i, k] = plant.CalcPointsPositions(ctx, frame, p_F, W)[2, 0] - model.foot_radius
    return out


def flight_metrics(times: np.ndarray, states: np.ndarray) -> dict:
    if len(times) < 2:
        return {"flight_fraction": 0.0, "flight_phases": 0, "flight_mean_duration_s": 0.0}
    clear = foot_clearance(states)
    flying = np.all(clear > FLIGHT_CLEARANCE_M, axis=0)
    dt = np.diff(times)
    fraction = float(np.sum(dt[flying[:-1]]) / (times[-1] - times[0]))
    durations, start = [], None
    for k, f in enumerate(flying):
        if f and start is None:
            start = times[k]
        elif not f and start is not None:
            durations.append(times[k] - start)
            start = None
    if start is not None:
        durations.append(times[-1] - start)
    durations = [d for d in durations if d >= FLIGHT_MIN_DURATION_S - 1e-9]
    return {
        "flight_fraction": fraction,
        "flight_phases": len(durations),
        "flight_mean_duration_s": float(np.mean(durations)) if durations else 0.0,
    }


def _cycle_time(config, gait: str) -> float:
    """Cycle time [s] of `gait` as the planner runs it (0 for stand)."""
    if gait not in DEFAULT_GAIT_PARAMETERS or gait == "stand":
        return 0.0
    return resolve_gait_parameters(config, gait).cycle_time or DEFAULT_GAIT_PARAMETERS[gait][0]


def compute_locomotion_metrics(
    scenario, times: np.ndarray, states: np.ndarray, settle_s: float = 1.0
) -> dict:
    out = flight_metrics(times, states)
    cmds = sorted(scenario.locomotion.commands, key=lambda c: c.t)
    if not cmds:
        return out
    bounds = [c.t for c in cmds] + [times[-1]]
    yaw = np.unwrap([yaw_rpy(states[0:4, k]) for k in range(states.shape[1])])
    xy = states[4:6]
    segments, err_v, err_w = [], [], []
    gait = scenario.locomotion.gait
    for c, t0, t1 in zip(cmds, bounds[:-1], bounds[1:]):
        gait = c.gait or gait
        a, b = t0 + settle_s, min(t1, float(times[-1]))  # a shortened run ends before t1
        cycle = _cycle_time(scenario.locomotion, gait)
        if cycle and b - a >= cycle:  # whole gait cycles: a periodic sway averages out
            b = a + math.floor((b - a) / cycle + 1e-9) * cycle
        k = np.nonzero((times >= a) & (times <= b + 1e-9))[0]
        if len(k) < 2 or b - a < 0.5:
            continue
        dt = times[k[-1]] - times[k[0]]
        d_world = xy[:, k[-1]] - xy[:, k[0]]
        # Mean velocity in the base-yaw frame: rotate the increments by the yaw along the way.
        incr = np.diff(xy[:, k], axis=1)
        ang = yaw[k[:-1]]
        vx = float(np.sum(np.cos(ang) * incr[0] + np.sin(ang) * incr[1]) / dt)
        vy = float(np.sum(-np.sin(ang) * incr[0] + np.cos(ang) * incr[1]) / dt)
        wz = float((yaw[k[-1]] - yaw[k[0]]) / dt)
        segments.append(
            {
                "t0": float(a),
                "t1": float(b),
                "commanded": [c.vx, c.vy, c.yaw_rate],
                "achieved": [vx, vy, wz],
                "distance_m": float(np.linalg.norm(d_world)),
            }
        )
        err_v += [vx - c.vx, vy - c.vy]
        err_w.append(wz - c.yaw_rate)
    path = float(np.sum(np.linalg.norm(np.diff(xy, axis=1), axis=0)))
    rms_v = float(math.sqrt(np.mean(np.square(err_v)))) if err_v else 0.0
    out.update(
        {
            "velocity_segments": segments,
            "velocity_tracking_rms_error": rms_v,
            "velocity_rms_error": rms_v,
            "yaw_rate_tracking_rms_error": float(math.sqrt(np.mean(np.square(err_w))))
            if err_w
            else 0.0,
            "distance_travelled_m": path,
        }
    )
    return out
