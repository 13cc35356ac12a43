"""Metrics of locomotion runs: commanded vs achieved base velocity per command segment.

For each segment of the scenario's command schedule (skipping `settle_s` after each change),
the achieved mean base velocity in the base-yaw frame (vx, vy) and yaw rate is compared with
the command. Keys: velocity_segments (list of {t0, t1, commanded, achieved}),
velocity_tracking_rms_error (m/s over vx, vy; rad/s separately as yaw_rate_tracking_rms_error),
distance_travelled_m.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RollPitchYaw


def _yaw(q) -> float:
    q = np.asarray(q, float)
    return RollPitchYaw(Quaternion(q / np.linalg.norm(q))).yaw_angle()


def compute_locomotion_metrics(scenario, times: np.ndarray, states: np.ndarray, settle_s: float = 1.0) -> dict:
    cmds = sorted(scenario.locomotion.commands, key=lambda c: c.t)
    if not cmds:
        return {}
    bounds = [c.t for c in cmds] + [times[-1]]
    yaw = np.unwrap([_yaw(states[0:4, k]) for k in range(states.shape[1])])
    xy = states[4:6]
    segments, err_v, err_w = [], [], []
    for c, t0, t1 in zip(cmds, bounds[:-1], bounds[1:]):
        a, b = t0 + settle_s, t1
        k = np.nonzero((times >= a) & (times <= b))[0]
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
        segments.append({"t0": float(a), "t1": float(b), "commanded": [c.vx, c.vy, c.yaw_rate],
                         "achieved": [vx, vy, wz], "distance_m": float(np.linalg.norm(d_world))})
        err_v += [vx - c.vx, vy - c.vy]
        err_w.append(wz - c.yaw_rate)
    path = float(np.sum(np.linalg.norm(np.diff(xy, axis=1), axis=0)))
    return {
        "velocity_segments": segments,
        "velocity_tracking_rms_error": float(math.sqrt(np.mean(np.square(err_v)))) if err_v else 0.0,
        "yaw_rate_tracking_rms_error": float(math.sqrt(np.mean(np.square(err_w)))) if err_w else 0.0,
        "distance_travelled_m": path,
    }
