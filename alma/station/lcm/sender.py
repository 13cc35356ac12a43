"""The controller side's outgoing messages: `CommandSender` and `StatusSender`.

Both turn their inputs into a message on an abstract output port, which an
`LcmPublisherSystem` publishes. Messages are stamped from the context clock (which follows
the robot's state messages): `utime` = t in µs, `seq` = t / period (strictly increasing,
one per control tick).

`CommandSender`: in the receiver's `RUNNING` mode the controller's torques go out as
`MODE_TORQUE`; in either damping mode — or if a torque is not finite — the command is
`MODE_DAMPING`: zero torque, kd = the configured damping gains, so the robot damps its joints.
Its `gripper_command` input (the station's `ports.GRIPPER_COMMAND`; unconnected or not finite:
closed) goes out as `joint_command_t.gripper` in either mode.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from alma.robot.model import RobotModel
from alma.station.lcm.codec import command_message, status_message
from alma.station.lcm.lcmtypes import controller_status_t, joint_command_t
from alma.station.lcm.receiver import (
    RUNNING,
    SAFETY_ACCEPTED,
    SAFETY_AGE,
    SAFETY_MODE,
    SAFETY_REJECTS,
    SAFETY_SIZE,
    SAFETY_STATE_UTIME,
)
from alma.station.lcm.safety import REJECT_KINDS

WBC_STATUS_SIZE = 5  # [status code, solve time s, QP failures, fallback ticks, clamp ticks]


def _stamp(t: float, period: float) -> tuple[int, int]:
    return int(round(t * 1e6)), int(round(t / period))


class CommandSender(LeafSystem):
    def __init__(self, model: RobotModel, period: float, damping_kd: np.ndarray):
        super().__init__()
        self.set_name("command_sender")
        self._model = model
        self._period = period
        self._kd = np.asarray(damping_kd, float)
        self._actuation = self.DeclareVectorInputPort("actuation", model.n_joints)
        self._safety = self.DeclareVectorInputPort("safety", SAFETY_SIZE)
        self._gripper = self.DeclareVectorInputPort("gripper_command", 1)
        self.DeclareAbstractOutputPort(
            "command", lambda: AbstractValue.Make(joint_command_t()), self._calc
        )

    def command(self, context) -> joint_command_t:
        t = context.get_time()
        utime, seq = _stamp(t, self._period)
        safety = self._safety.Eval(context)
        tau = self._actuation.Eval(context)
        state_utime = int(safety[SAFETY_STATE_UTIME])
        gripper = joint_command_t.GRIPPER_CLOSED
        if self._gripper.HasValue(context):
            u = float(self._gripper.Eval(context)[0])
            if np.isfinite(u) and round(u) == joint_command_t.GRIPPER_OPEN:
                gripper = joint_command_t.GRIPPER_OPEN
        if int(safety[SAFETY_MODE]) == RUNNING and np.all(np.isfinite(tau)):
            return command_message(
                self._model,
                utime,
                state_utime,
                seq,
                joint_command_t.MODE_TORQUE,
                tau,
                gripper=gripper,
            )
        n = self._model.n_joints
        return command_message(
            self._model,
            utime,
            state_utime,
            seq,
            joint_command_t.MODE_DAMPING,
            np.zeros(n),
            kd=self._kd,
            gripper=gripper,
        )

    def _calc(self, context, output):
        output.set_value(self.command(context))


class StatusSender(LeafSystem):
    """The receiver's safety vector and the WBC's `status` / `task_errors` (when connected)."""

    def __init__(self, period: float, task_names: tuple[str, ...]):
        super().__init__()
        self.set_name("status_sender")
        self._period = period
        self._task_names = tuple(task_names)
        self._safety = self.DeclareVectorInputPort("safety", SAFETY_SIZE)
        self._wbc_status = self.DeclareVectorInputPort("controller_status", WBC_STATUS_SIZE)
        self._task_errors = self.DeclareVectorInputPort("task_errors", len(self._task_names))
        self.DeclareAbstractOutputPort(
            "status", lambda: AbstractValue.Make(controller_status_t()), self._calc
        )

    def status(self, context) -> controller_status_t:
        t = context.get_time()
        utime, seq = _stamp(t, self._period)
        s = self._safety.Eval(context)
        solve_status, solve_time = -1, 0.0
        if self._wbc_status.HasValue(context):
            w = self._wbc_status.Eval(context)
            solve_status, solve_time = int(w[0]), float(w[1])
        errors = {}
        if self._task_errors.HasValue(context):
            errors = dict(
                zip(self._task_names, (float(e) for e in self._task_errors.Eval(context)))
            )
        rejects = {k: int(c) for k, c in zip(REJECT_KINDS, s[SAFETY_REJECTS:])}
        return status_message(
            utime,
            seq,
            int(s[SAFETY_MODE]),
            float(s[SAFETY_AGE]),
            solve_status,
            solve_time,
            errors,
            int(s[SAFETY_ACCEPTED]),
            rejects,
        )

    def _calc(self, context, output):
        output.set_value(self.status(context))
