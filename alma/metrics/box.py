"""Metrics of picking up, carrying and putting down a box with a human (`box_delivery:`), from
the logs of a run (evaluation only: the simulator's truth, never read by the controller).

- `box_lifted`: the box rose at least half the behaviour's `lift_height` above where it rested;
  `box_lift_max_m`;
- `delivery_error_m`: at the end of the run, the distance between the box's grasp frame (the
  point the gripper held) and the `place_position` it was to be put down at;
- `box_delivered`: the gripper opened on the target (`box_opened_at_s`), the box was not dropped
  on the way, and it rests within `DELIVERY_TOLERANCE_M` of the place position;
- `robot_weight_share`: the mean share of the box's weight the robot carried while carrying
  (phase CARRY), −f̂_z / (m g) with f̂ the *estimated* gripper force (the contact estimator, from
  the joint torques) and m the box's true mass; `human_weight_share` the same of the human's
  applied vertical force; `robot_weight_share_min` the least 1 s mean of the robot's share;
- `box_phase_<NAME>_s`: when the behaviour entered each phase.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from alma.common.layouts import LAMBDA, POSE
from alma.common.so3 import unit_quaternion
from alma.manipulation.box_delivery import CARRY, PHASES, STATUS

DELIVERY_TOLERANCE_M = 0.10
GRAVITY = 9.81


def _data(built, context, name):
    log = built.logs[name].FindLog(context)
    return log.sample_times(), log.data()


def _grasp_point(poses: np.ndarray, k: int, X_BH: RigidTransform) -> np.ndarray:
    X = RigidTransform(
        RotationMatrix(unit_quaternion(poses[POSE["quaternion"], k])), poses[POSE["position"], k]
    )
    return (X @ X_BH).translation()


def box_delivery_metrics(scenario, built, context, events, dropped: bool) -> dict:
    """`events`: the box's `GraspEvents` (or None); `dropped`: `human_metrics`' verdict."""
    c = scenario.box_delivery
    plant = built.station.plant
    box = next(o for o in scenario.scene_objects if o.name == c.box)
    instance = built.manipulation.box_instance
    X_BH = plant.GetFrameByName(c.grasp_frame, instance).GetFixedPoseInBodyFrame()
    mass = plant.get_body(plant.GetBodyIndices(instance)[0]).default_mass()
    t, poses = _data(built, context, f"object_poses_{box.name}")
    z = poses[POSE["position"]][2]
    lift = float(z.max() - z[0])
    out: dict = {"box_lift_max_m": lift, "box_lifted": bool(lift >= 0.5 * c.lift_height)}
    p_end = _grasp_point(poses, poses.shape[1] - 1, X_BH)
    error = float(np.linalg.norm(p_end - np.asarray(c.place_position, float)))
    out["delivery_error_m"] = error
    opened = events is not None and events.opened_at is not None
    out["box_opened_at_s"] = float(events.opened_at) if opened else None
    out["box_delivered"] = bool(opened and not dropped and error <= DELIVERY_TOLERANCE_M)
    ts, status = _data(built, context, "box_status")
    phase = status[STATUS.index("phase")]
    for k, name in enumerate(PHASES):
        hit = np.flatnonzero(np.abs(phase - k) < 0.5)
        out[f"box_phase_{name}_s"] = float(ts[hit[0]]) if hit.size else None
    _, est = _data(built, context, "estimated_contact_forces")
    _, hand = _data(built, context, "human")
    n = min(len(ts), est.shape[1], hand.shape[1])
    carry = np.abs(phase[:n] - CARRY) < 0.5
    weight = mass * GRAVITY
    robot = -est[LAMBDA["gripper_force"]][2, :n] / weight
    human = hand[5, :n] / weight
    if carry.any():
        out["robot_weight_share"] = float(robot[carry].mean())
        out["human_weight_share"] = float(human[carry].mean())
        dt = float(ts[1] - ts[0]) if len(ts) > 1 else 1.0
        w = max(1, int(round(1.0 / dt)))
        r = robot[carry]
        means = np.convolve(r, np.ones(w) / w, mode="valid") if r.size >= w else r[None].mean(1)
        out["robot_weight_share_min"] = float(means.min())
    else:
        out.update(robot_weight_share=None, human_weight_share=None, robot_weight_share_min=None)
    return out
