"""Metrics of the manipulation experiments, from the logs of a run (evaluation only: the
simulator's truth is used here, never by the controller). Robot poses come from the judged state
(`Built.judged_state_log`: the simulated truth whenever the simulator has it, see `alma.metrics.state`).

- gripper held fixed in I (`gripper:` in frame I, no waypoints, no door): `torso_travel_m` (max
  horizontal displacement of the base from r_IB0), `torso_path_length_m`,
  `gripper_max_deviation_m` and `gripper_rms_deviation_m` (|r_IG − r_IG0|), where r_IB0, r_IG0
  are the positions at `settle_s`, the deviations over the rest of the run;
- a human pulling a grasped object (`human:`): `box_dropped` (the grip slipped or the object
  left the gripper by > 5 cm), `grip_force_max_N`, `human_path_tracking_error_m` (RMS horizontal
  distance between where the human holds the object and the hand's path point at the same time,
  while the path runs and after), `human_lead_max_m`, `human_cross_track_max_m` (farthest the held
  point strays from the path's polyline), `human_path_final_error_m`, `distance_travelled_m`
  (the base's path length), `walking_time_s` (with force-triggered walking);
- a door (`door_opening:`): `door_angle_max_deg`, `door_angle_final_deg` (the leaf's true yaw),
  `door_angle_estimate_max_error_deg` (the behaviour's θ̂ against it, while pushing),
  `base_past_door_plane_m` (the base origin's largest distance beyond the door plane),
  `base_passed_door` (≥ `PASS_MARGIN_M` beyond it, inside the doorway), `gripper_force_rel_error`
  (mean ‖f̂ − f_cmd‖ / mean ‖f_cmd‖ of the estimated vs the commanded gripper force while pushing,
  skipping the first `settle_s`), `door_torque_rel_error` (the simulator's truth: the hinge torque
  the door felt, from its motion and parameters, vs the commanded force's torque about the hinge),
  `push_start_s`, `grasp_engaged_s`; the unlock phase: `unlock_start_s`, `door_unlocked_s` (when
  the behaviour saw the unlock, from its own estimates), `door_latch_released_s` (the simulator's
  truth: the handle past the door's unlock angle), `handle_angle_max_deg` (the true lever angle),
  `door_stuck` (the behaviour ended in DOOR_STUCK), `door_stuck_s`, `gripper_opened_s` (the
  gripper command opened the grasp: DOOR_STUCK's release).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from alma.common.layouts import FORCE_WALKING_STATUS, LAMBDA, POSE, WRENCH
from alma.common.so3 import unit_quaternion, yaw_from_matrix
from alma.manipulation.door import DOOR_STUCK, GAVE_UP, PUSH, STATUS
from alma.metrics.box import box_delivery_metrics
from alma.robot.model import load_robot_model
from alma.station.sim.door_model import DoorModel
from alma.station.sim.human import hand_offset

PASS_MARGIN_M = 0.3  # the base origin this far beyond the door plane: the torso is through
DROP_SEPARATION_M = 0.05


def _log(built, context, name):
    log = built.logs.get(name)
    if log is None:
        return None, None
    data = log.FindLog(context)
    return data.sample_times(), data.data()


def gripper_poses(X: np.ndarray) -> list:
    """X_WG at each logged state (forward kinematics on the robot's model)."""
    plant, _, model = load_robot_model()
    ctx = plant.CreateDefaultContext()
    G = plant.GetFrameByName(model.gripper_frame)
    out = []
    for k in range(X.shape[1]):
        plant.SetPositions(ctx, X[: model.nq, k])
        out.append(G.CalcPoseInWorld(ctx))
    return out


def gripper_positions(X: np.ndarray) -> np.ndarray:
    return np.array([P.translation() for P in gripper_poses(X)]).reshape(-1, 3)


def gripper_hold_metrics(times, X, settle_s: float = 0.5) -> dict:
    """Torso travel and gripper deviation from their positions at `settle_s` (module docstring)."""
    k0 = int(np.searchsorted(times, settle_s))
    if k0 >= len(times):  # a run that ends before it settles: judged over all of it
        k0 = 0
    p_G = gripper_positions(X[:, k0:])
    base = X[4:6, k0:].T
    dev = np.linalg.norm(p_G - p_G[0], axis=1)
    travel = np.linalg.norm(base - base[0], axis=1)
    return {
        "torso_travel_m": float(travel.max()),
        "torso_path_length_m": float(np.sum(np.linalg.norm(np.diff(base, axis=0), axis=1))),
        "gripper_max_deviation_m": float(dev.max()),
        "gripper_rms_deviation_m": float(np.sqrt(np.mean(dev**2))),
    }


def _polyline_distance(p: np.ndarray, poly: np.ndarray) -> float:
    if len(poly) == 1:
        return float(np.linalg.norm(p - poly[0]))
    best = math.inf
    for a, b in zip(poly[:-1], poly[1:]):
        ab = b - a
        s = 0.0 if not ab.any() else float(np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0))
        best = min(best, float(np.linalg.norm(p - (a + s * ab))))
    return best


def human_metrics(scenario, built, context) -> dict:
    h = scenario.human
    out: dict = {}
    t, hand = _log(built, context, "human")
    _, poses = _log(built, context, f"object_poses_{h.object}")
    n = min(len(t), poses.shape[1])
    t, hand, poses = t[:n], hand[:, :n], poses[:, :n]
    grip = np.zeros((n, 3))
    p_BQ = np.asarray(h.grip_point, float)
    for k in range(n):
        X = RigidTransform(
            RotationMatrix(unit_quaternion(poses[POSE["quaternion"], k])),
            poses[POSE["position"], k],
        )
        grip[k] = X.multiply(p_BQ)
    start = h.path[0].t if h.path else 0.0
    sel = t >= start
    lead = np.linalg.norm(grip[sel, :2] - hand[:2, sel].T, axis=1)
    origin = hand[:2, 0] - hand_offset(h.path, t[0])[0]
    poly = np.array([origin + np.asarray(p.xy, float) for p in h.path]) if h.path else origin[None]
    cross = [_polyline_distance(p, poly) for p in grip[sel, :2]]
    out.update(
        human_path_tracking_error_m=float(np.sqrt(np.mean(lead**2))) if lead.size else 0.0,
        human_lead_max_m=float(lead.max()) if lead.size else 0.0,
        human_cross_track_max_m=float(max(cross)) if cross else 0.0,
        human_path_final_error_m=float(np.linalg.norm(grip[-1, :2] - poly[-1])),
        human_force_max_N=float(np.linalg.norm(hand[3:6], axis=0).max()),
    )
    # Dropped: the grip slipped, or the object is no longer at the gripper.
    state = built.judged_state_log.FindLog(context)
    X = state.data()
    m = min(X.shape[1], n)
    X_WG = gripper_poses(X[:, :m])
    p_G_box = np.array(
        [X_WG[k].inverse().multiply(poses[POSE["position"], k]) for k in range(m)]
    )  # box origin in G
    events = _grasp_events(built, h.object)
    p_G_box = p_G_box[_held(t[:m], events)]  # picked up later / put down: while held
    sep = np.linalg.norm(p_G_box - p_G_box[0], axis=1) if len(p_G_box) else np.zeros(1)
    released = events is not None and events.released_at is not None
    out["box_dropped"] = bool(released or sep.max() > DROP_SEPARATION_M)
    out["box_separation_max_m"] = float(sep.max())
    if events is not None:
        out["grip_force_max_N"] = float(events.max_force)
        if released:
            out["box_released_at_s"] = float(events.released_at)
    xy = X[4:6]
    out["distance_travelled_m"] = float(np.sum(np.linalg.norm(np.diff(xy, axis=1), axis=0)))
    tw, status = _log(built, context, "force_walking_status")
    if status is not None and status.shape[1] > 1:
        out["walking_time_s"] = float(
            np.sum(status[FORCE_WALKING_STATUS.index("walking"), :-1] > 0.5) * (tw[1] - tw[0])
        )
    return out


def _held(t: np.ndarray, events) -> np.ndarray:
    """The samples while the object was held: from the grasp (t = 0 for one held from the start)
    to a commanded opening (`GraspEvents.opened_at`)."""
    sel = np.ones(len(t), bool)
    if events is not None and events.engaged_at is not None and events.engaged_at > 0:
        sel &= t >= events.engaged_at
    elif events is not None and events.engaged_at is None:
        sel[:] = False
    if events is not None and events.opened_at is not None:
        sel &= t < events.opened_at
    return sel


def _grasp_events(built, name):
    for mon in built.monitors:
        events = getattr(mon, "events", {})
        if name in events:
            return events[name]
    return None


def door_metrics(scenario, built, context, settle_s: float = 0.25) -> dict:
    c = scenario.door_opening
    obj = next(o for o in scenario.scene_objects if o.name == c.door)
    model = obj.door or DoorModel()
    X_WD = RigidTransform(RollPitchYaw(np.radians(obj.rpy_deg)), obj.xyz)
    t, poses = _log(built, context, f"object_poses_{c.door}")
    leaf = poses[POSE.size : 2 * POSE.size]  # bodies: frame, leaf
    R0 = RotationMatrix(unit_quaternion(leaf[POSE["quaternion"], 0])).matrix()
    angle = np.array(
        [
            abs(yaw_from_matrix(M))
            for M in (
                RotationMatrix(unit_quaternion(leaf[POSE["quaternion"], k])).matrix() @ R0.T
                for k in range(leaf.shape[1])
            )
        ]
    )
    X = built.judged_state_log.FindLog(context).data()
    base_D = np.array([X_WD.inverse().multiply(X[4:7, k]) for k in range(X.shape[1])])
    past = base_D[:, 0]
    inside = np.abs(base_D[:, 1]) < model.width / 2
    out = {
        "door_angle_max_deg": float(np.degrees(angle.max())),
        "door_angle_final_deg": float(np.degrees(angle[-1])),
        "base_past_door_plane_m": float(past.max()),
        "base_passed_door": bool(np.any((past >= PASS_MARGIN_M) & inside)),
    }
    ts, status = _log(built, context, "door_status")
    st = dict(zip(STATUS, status))
    pushing = np.abs(st["phase"] - PUSH) < 0.5
    gave_up = np.abs(st["phase"] - GAVE_UP) < 0.5
    out["door_gave_up_s"] = float(ts[np.argmax(gave_up)]) if gave_up.any() else None
    out.update(_unlock_metrics(model, t, poses, ts, st))
    events = _grasp_events(built, c.door)
    if events is not None and events.engaged_at is not None:
        out["grasp_engaged_s"] = float(events.engaged_at)
    out["gripper_opened_s"] = None if events is None else events.opened_at  # (DOOR_STUCK)
    if not pushing.any():
        out.update(gripper_force_rel_error=None, push_start_s=None)
        return out
    t_push = float(ts[np.argmax(pushing)])
    out["push_start_s"] = t_push
    n = min(len(ts), angle.size)
    sel = pushing[:n]
    out["door_angle_estimate_max_error_deg"] = float(
        np.degrees(np.max(np.abs(np.abs(st["door_angle_rad"][:n]) - angle[:n])[sel]))
    )
    tw, ref = _log(built, context, "gripper_wrench_ref")
    _, est = _log(built, context, "estimated_contact_forces")
    m = min(len(tw), est.shape[1])
    ok = (tw[:m] >= t_push + settle_s) & (np.linalg.norm(ref[WRENCH["force"], :m], axis=0) > 1.0)
    if ok.any():
        f_cmd, f_est = ref[WRENCH["force"], :m][:, ok], est[LAMBDA["gripper_force"], :m][:, ok]
        out["gripper_force_rel_error"] = float(
            np.mean(np.linalg.norm(f_est - f_cmd, axis=0)) / np.mean(np.linalg.norm(f_cmd, axis=0))
        )
        out["gripper_force_commanded_max_N"] = float(np.linalg.norm(f_cmd, axis=0).max())
        out["door_torque_rel_error"] = _door_torque_error(
            model, X_WD, angle[:m], tw[:m], ref[WRENCH["force"], :m], built, context, ok
        )
    else:
        out["gripper_force_rel_error"] = None
    return out


def _first_positive(x: np.ndarray) -> float | None:
    return float(x[x > 0][0]) if np.any(x > 0) else None


def _unlock_metrics(model: DoorModel, t, poses, ts, st) -> dict:
    """The unlock phase: the behaviour's times (status) and the true lever angle (poses: frame,
    leaf, lever), which released the latch once past `unlock_angle_deg`."""
    stuck = np.abs(st["phase"] - DOOR_STUCK) < 0.5
    out = {
        "unlock_start_s": _first_positive(st["unlock_start_s"]),
        "door_unlocked_s": _first_positive(st["unlocked_s"]),
        "door_stuck": bool(stuck.any()),
        "door_stuck_s": float(ts[np.argmax(stuck)]) if stuck.any() else None,
    }
    if poses.shape[0] >= 3 * POSE.size:
        q = POSE["quaternion"]
        leaf, lever = poses[POSE.size : 2 * POSE.size][q], poses[2 * POSE.size :][q]
        phi = np.array(
            [
                RotationMatrix(unit_quaternion(leaf[:, k]))
                .inverse()
                .multiply(RotationMatrix(unit_quaternion(lever[:, k])))
                .ToAngleAxis()
                .angle()
                for k in range(leaf.shape[1])
            ]
        )
        past = phi >= math.radians(model.unlock_angle_deg)
        out["handle_angle_max_deg"] = float(np.degrees(phi.max()))
        latched = model.latched and bool(past.any())
        out["door_latch_released_s"] = float(t[np.argmax(past)]) if latched else None
    return out


def _door_torque_error(
    model, X_WD, angle, t, f_cmd, built, context, sel, smooth_s: float = 0.05
) -> float:
    """The door's truth against the command: the hinge torque the robot applied, from the leaf's
    motion and the door's own (simulator-side) parameters, τ = I θ̈ + b θ̇ + k (θ − θ_ref), vs the
    commanded push's torque about the hinge, ((p_G − p_hinge) × (−f_cmd))·axis. Mean |error| over
    mean |commanded| where `sel`. θ̇, θ̈ by finite differences smoothed over `smooth_s`."""
    dt = float(np.median(np.diff(t)))
    k = max(1, int(round(smooth_s / dt)))
    kernel = np.ones(k) / k
    th = np.convolve(angle, kernel, mode="same")
    thd = np.convolve(np.gradient(th, dt), kernel, mode="same")
    thdd = np.gradient(thd, dt)
    m, w, d = model.leaf_mass, model.width, model.thickness
    inertia = m * (w * w + d * d) / 12 + m * (w / 2) ** 2
    inertia += model.handle_mass * (w - model.handle_inset) ** 2  # the lever, about the hinge
    tau_true = (
        inertia * thdd
        + model.hinge_damping * thd
        + model.hinge_stiffness * (th - model.spring_reference)
    )
    side = 1.0 if model.hinge == "left" else -1.0
    hinge = X_WD.multiply([0.0, side * w / 2, 0.0])
    axis = X_WD.rotation().multiply([0.0, 0.0, side])
    X = built.judged_state_log.FindLog(context).data()
    n = min(len(t), X.shape[1])
    p_G = gripper_positions(X[:, :n])
    tau_cmd = np.array([np.dot(np.cross(p_G[i] - hinge, -f_cmd[:, i]), axis) for i in range(n)])
    sel = sel[:n] & (np.arange(n) > k) & (np.arange(n) < n - k)
    return float(np.mean(np.abs(tau_true[:n][sel] - tau_cmd[sel])) / np.mean(np.abs(tau_cmd[sel])))


def compute_manipulation_metrics(scenario, built, context, settle_s: float = 0.5) -> dict:
    out: dict = {}
    g = scenario.gripper
    if (
        g is not None
        and g.frame == "I"
        and not g.waypoints
        and scenario.door_opening is None
        and scenario.box_delivery is None
    ):
        log = built.judged_state_log.FindLog(context)
        out.update(gripper_hold_metrics(log.sample_times(), log.data(), settle_s))
    if scenario.human is not None and built.station.plant is not None:
        out.update(human_metrics(scenario, built, context))
        if scenario.box_delivery is not None:
            events = _grasp_events(built, scenario.box_delivery.box)
            out.update(box_delivery_metrics(scenario, built, context, events, out["box_dropped"]))
    if scenario.door_opening is not None and built.station.plant is not None:
        out.update(door_metrics(scenario, built, context))
    return out
