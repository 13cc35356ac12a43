"""`ReachGovernor`: a base-velocity governor between the commands and the locomotion planner
(issue 17 item 4), the LeafSystem adapter of `reach_limit.py` (the workspace model, the
prediction and the scale are documented there).

A periodic discrete update at the planner's rate reads the command, the estimated base pose and
the gripper reference, and stores the governed command with its diagnostics in the Context
(`REACH_GOVERNOR_STATE`). The command is the `base_velocity_command` input when it is connected
(a gamepad), else the scenario's command schedule at the planner's next reference time, so an
unlimited command reaches the planner as the schedule would. The governor limits only while the
gripper is held in I (`gripper_status`' frame; unconnected: the gripper's configured frame).

Ports — inputs: `estimated_state` (nq + nv), `gripper_ref` (19, `control/references.py`),
`base_velocity_command` (3, optional), `gripper_status` (3, `GripperReference`'s, optional).
Outputs: `base_velocity_command` (3, [vx, vy, ω_z] in the base-yaw frame, zero-order hold) and
`diagnostics` (the whole state, `REACH_GOVERNOR_STATE`).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem
from pydrake.systems.primitives import LogVectorOutput

from alma.common.layouts import POSE
from alma.common.layouts import REACH_GOVERNOR_STATE as STATE
from alma.manipulation.pose_integration import (
    FRAME_I,
    base_pose_and_twist,
    frame_index,
    pose_from_vector,
)
from alma.planning import reach_limit
from alma.planning.config import Locomotion
from alma.planning.locomotion import LocomotionCore
from alma.robot.model import load_robot_model
from alma.station import ports

STATUS_FRAME = 0  # `GripperReference.status`: [frame, trajectory phase, rejected ticks]


def arm_reach(plant, model) -> reach_limit.ArmReach:
    """S (joint 2's origin) in B, W (the point nearest the last three joint axes: the wrist
    centre) in G and L = |S J3| + |J3 W|, at the model's nominal pose."""
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, model.q_nominal)
    X_BW = plant.GetBodyByName(model.base_body).body_frame().CalcPoseInWorld(ctx).inverse()
    origins, A, r = [], np.zeros((3, 3)), np.zeros(3)
    for k, name in enumerate(model.arm_joints):
        joint = plant.GetJointByName(name)
        X = X_BW @ joint.frame_on_child().CalcPoseInWorld(ctx)
        origins.append(X.translation())
        if k >= 3:
            axis = X.rotation() @ joint.revolute_axis()
            P = np.eye(3) - np.outer(axis, axis)
            A += P
            r += P @ X.translation()
    w_B = np.linalg.solve(A, r)
    X_BG = X_BW @ plant.GetFrameByName(model.gripper_frame).CalcPoseInWorld(ctx)
    s_B, j3 = origins[1], origins[2]
    reach = float(np.linalg.norm(j3 - s_B) + np.linalg.norm(w_B - j3))
    return reach_limit.ArmReach(s_B=s_B, w_G=X_BG.inverse() @ w_B, reach=reach)


class ReachGovernor(LeafSystem):
    def __init__(self, config: Locomotion, gripper_frame: int = FRAME_I, robot=None):
        """`config`: the scenario's locomotion (its `reach_limit`, rate and command schedule);
        `gripper_frame`: the gripper's frame when `gripper_status` is unconnected; `robot`: the
        diagram's (plant, instance, RobotModel)."""
        super().__init__()
        self.set_name("reach_governor")
        limit = config.reach_limit
        if limit is None:
            raise ValueError("ReachGovernor: the locomotion config has no reach_limit")
        plant, _, model = robot or load_robot_model()
        self.model = model
        arm = arm_reach(plant, model)
        self.params = reach_limit.GovernorParams(
            arm, limit.margin, limit.inner_reach, limit.horizon, limit.rise_time
        )
        if not 0.0 <= self.params.inner < self.params.outer:
            raise ValueError(
                f"locomotion.reach_limit: inner_reach + margin ({self.params.inner:.3f} m) must "
                f"be below the arm's reach − margin ({self.params.outer:.3f} m)"
            )
        self._schedule = LocomotionCore(config, model.legs)  # (its command_at only)
        self._frame0 = int(gripper_frame)
        self._period = 1.0 / config.rate_hz
        self._state = self.DeclareDiscreteState(reach_limit.initial_state())
        self._x = self.DeclareVectorInputPort("estimated_state", model.nq + model.nv)
        self._ref = self.DeclareVectorInputPort("gripper_ref", 19)
        self._cmd = self.DeclareVectorInputPort("base_velocity_command", 3)
        self._status = self.DeclareVectorInputPort("gripper_status", 3)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareVectorOutputPort(
            "base_velocity_command",
            3,
            lambda c, out: out.SetFromVector(
                c.get_discrete_state(self._state).value()[STATE["command"]]
            ),
            prerequisites_of_calc={self.discrete_state_ticket(self._state)},
        )
        self.DeclareStateOutputPort("diagnostics", self._state)

    def _initialize(self, context, state):
        self._step(context, state, reach_limit.initial_state(), context.get_time())

    def _update(self, context, state):
        previous = context.get_discrete_state(self._state).value()
        self._step(context, state, previous, context.get_time() + self._period)

    def _step(self, context, state, previous, t_ref: float):
        """One governor tick at the planner's reference time `t_ref` (its schedule's)."""
        if self._cmd.HasValue(context):
            command = np.array(self._cmd.Eval(context), float)
        else:
            c = self._schedule.command_at(t_ref)
            command = np.array([c.vx, c.vy, c.yaw_rate])
        frame = self._frame0
        if self._status.HasValue(context):
            f = self._status.Eval(context)[STATUS_FRAME]
            frame = int(round(f)) if np.isfinite(f) else self._frame0
        m = self.model
        x = self._x.Eval(context)
        ref = self._ref.Eval(context)[: POSE.size]
        if np.all(np.isfinite(x)) and np.all(np.isfinite(ref)):
            X_IB, _ = base_pose_and_twist(x[: m.nq], x[m.nq :])
            X_IG = pose_from_vector(ref)
            pose = (X_IB.translation(), X_IB.rotation().matrix())
            target = (X_IG.translation(), X_IG.rotation().matrix())
        else:  # (the core rejects the tick: the base stops)
            pose = target = (np.full(3, np.nan), np.full((3, 3), np.nan))
        new = reach_limit.step(
            previous, self.params, t_ref, self._period, command, *pose, *target, frame == FRAME_I
        )
        state.get_mutable_vector(self._state).SetFromVector(new)


def add_reach_governor(builder, scenario, station, planner, manip, robot, period):
    """`locomotion.reach_limit`'s `ReachGovernor` into the planner's command input, its
    `diagnostics` logged as `reach_governor` (None without a `reach_limit`): the pose held is the
    `GripperReference`'s."""
    if scenario.locomotion.reach_limit is None:
        return None
    if manip is None or manip.gripper is None or manip.walker is not None or manip.door is not None:
        raise ValueError(
            "locomotion.reach_limit: needs a `gripper:` block and no other base command source "
            "(force_walking, door_opening)"
        )
    frame = frame_index(scenario.gripper.frame)
    governor = builder.AddSystem(ReachGovernor(scenario.locomotion, frame, robot))
    builder.Connect(
        station.diagram.GetOutputPort(ports.ESTIMATED_STATE),
        governor.GetInputPort("estimated_state"),
    )
    for name, port in (("gripper_ref", "gripper_ref"), ("status", "gripper_status")):
        builder.Connect(manip.gripper.GetOutputPort(name), governor.GetInputPort(port))
    builder.Connect(
        governor.GetOutputPort("base_velocity_command"),
        planner.GetInputPort("base_velocity_command"),
    )
    log = LogVectorOutput(governor.GetOutputPort("diagnostics"), builder, period)
    log.set_name("reach_governor_log")
    manip.logs["reach_governor"] = log
    return governor


def governor_metrics(built, context) -> dict:
    """`reach_limit.summary` of the run's `reach_governor` log (empty without a governor)."""
    log = built.logs.get("reach_governor")
    if log is None:
        return {}
    data = log.FindLog(context)
    return reach_limit.summary(data.sample_times(), data.data())
