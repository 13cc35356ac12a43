"""`CommandApplier`: the robot side of the command channel — validation, watchdog, joint law.

Input `lcm_message` is the `Received` value of an `LcmSubscriberSystem` (with
`TaggedSerializer`) on the command channel; `estimated_state` is the robot's [q; v]. A
periodic update at the plant's rate passes the latest command through the gate
(`lcm_safety.gate`) and keeps the last valid one. The `actuation` output is, per joint,

    τ = clamp(torque + kp (position − q) + kd (velocity − q̇), ±effort limit)

for the last valid command while it is fresh (mode COMMANDED, or DAMPING when the
controller sent its damping command); after `command_timeout` without a valid command it
is τ = −kd_damping q̇ (mode TIMEOUT_DAMPING); before the first command τ = 0 (WAITING).
A new controller (any sequence number) is accepted while the link is timed out. Like the
controller's receiver (both are `lcm_gated.GatedReceiver`s: one judgement of the current
message, shared by the outputs and the update), the output sees a command that arrived just
before the update, and rejection kinds and mode changes are logged once.

Outputs: `actuation` (joint_names order), `mode` (robot_state_t.MODE_*), `book` (the gate's
book, for the summary).
"""

from __future__ import annotations

import logging

import numpy as np

from alma.robot.model import RobotModel
from alma.station.lcm.codec import decode_command
from alma.station.lcm.gated import GatedReceiver
from alma.station.lcm.lcmtypes import joint_command_t, robot_state_t
from alma.station.lcm.safety import GateBook

log = logging.getLogger("alma.station.lcm.robot_sim")

WAITING = robot_state_t.MODE_WAITING
COMMANDED = robot_state_t.MODE_COMMANDED
DAMPING = robot_state_t.MODE_DAMPING
TIMEOUT_DAMPING = robot_state_t.MODE_TIMEOUT_DAMPING
MODE_NAMES = {
    WAITING: "waiting for the first command",
    COMMANDED: "commanded",
    DAMPING: "damping (commanded)",
    TIMEOUT_DAMPING: "no valid command: joint damping",
}
_FIELDS = ("torque", "position", "velocity", "kp", "kd")


def joint_torques(
    command: np.ndarray, q: np.ndarray, qd: np.ndarray, limit: np.ndarray
) -> np.ndarray:
    """τ of a stored command (rows: torque, position, velocity, kp, kd), clamped to ±limit."""
    torque, position, velocity, kp, kd = command
    return np.clip(torque + kp * (position - q) + kd * (velocity - qd), -limit, limit)


class CommandApplier(GatedReceiver):
    def __init__(
        self,
        model: RobotModel,
        period: float,
        command_timeout: float,
        damping_kd: np.ndarray,
        channel: str = "",
    ):
        super().__init__(
            "command_applier",
            model,
            joint_command_t,
            decode_command,
            command_timeout,
            "command",
            channel,
            log,
        )
        self._kd = np.asarray(damping_kd, float)
        self._limit = np.asarray(model.effort_limit, float)
        self._qj, self._vj = model.joint_q_indices, model.joint_v_indices
        n = model.n_joints
        self._state = self.DeclareVectorInputPort("estimated_state", model.nq + model.nv)
        self._command = self.DeclareDiscreteState(len(_FIELDS) * n)
        self._command_mode = self.DeclareDiscreteState(1)
        self._gripper = self.DeclareDiscreteState(1)  # the last accepted command's gripper
        self._last_mode = self.DeclareDiscreteState([float(WAITING)])  # (the mode log's)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("actuation", n, self._calc_actuation)
        self.DeclareVectorOutputPort(
            "mode", 1, lambda c, out: out.SetAtIndex(0, self._evaluate(c)[2])
        )
        self.DeclareVectorOutputPort(
            "gripper_command",
            1,
            lambda c, out: out.SetFromVector(c.get_discrete_state(self._gripper).get_value()),
            prerequisites_of_calc={self.discrete_state_ticket(self._gripper)},
        )
        self.DeclareVectorOutputPort(
            "book",
            GateBook.SIZE,
            lambda c, out: out.SetFromVector(self._evaluate(c)[0].to_vector()),
        )

    def _values(self, context, book, verdict, decoded):
        """(mode, command rows (5, n)): `_evaluate` returns (book, verdict, mode, rows, decoded)."""
        if verdict is not None and verdict.accepted:
            rows = np.array([getattr(decoded, f) for f in _FIELDS])
            command_mode = decoded.mode
        else:
            ds = context.get_discrete_state()
            rows = ds.get_value(self._command).reshape(len(_FIELDS), -1).copy()
            command_mode = int(ds.get_value(self._command_mode)[0])
        if book.accepted == 0:
            mode = WAITING
        elif book.stale(context.get_time(), self._max_age):
            mode = TIMEOUT_DAMPING
        else:
            mode = DAMPING if command_mode == joint_command_t.MODE_DAMPING else COMMANDED
        return mode, rows

    def _calc_actuation(self, context, output):
        _, _, mode, rows, _ = self._evaluate(context)
        x = self._state.Eval(context)
        m = self._model
        q, qd = x[: m.nq][self._qj], x[m.nq :][self._vj]
        if mode in (COMMANDED, DAMPING):
            tau = joint_torques(rows, q, qd, self._limit)
        elif mode == TIMEOUT_DAMPING:
            tau = np.clip(-self._kd * qd, -self._limit, self._limit)
        else:
            tau = np.zeros(m.n_joints)
        output.SetFromVector(tau if np.all(np.isfinite(tau)) else np.zeros(m.n_joints))

    def _update(self, context, state):
        book, verdict, mode, rows, decoded = self._evaluate(context)
        self._record(state, book, verdict, decoded)
        if verdict is not None and verdict.accepted:
            state.get_mutable_vector(self._command).SetFromVector(rows.reshape(-1))
            state.get_mutable_vector(self._command_mode).SetFromVector([decoded.mode])
            state.get_mutable_vector(self._gripper).SetFromVector([decoded.gripper])
        last = state.get_mutable_vector(self._last_mode)
        if mode != last.GetAtIndex(0):
            level = logging.INFO if mode == COMMANDED else logging.WARNING
            log.log(level, "robot t=%.3f s: %s", context.get_time(), MODE_NAMES[mode])
            last.SetAtIndex(0, float(mode))
