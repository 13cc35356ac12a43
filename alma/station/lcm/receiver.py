"""`StateReceiver`: robot state messages → the station's controller-facing outputs.

Input `lcm_message` is the `Received` value of an `LcmSubscriberSystem` (with
`TaggedSerializer`) on the state channel. An update passes the latest message through the
gate (`lcm_safety.gate`) and keeps the last accepted state, the book and the counters in
discrete state; it is a forced update, which `lcm_loop.ControllerLoop` runs as each message
arrives (so every message is judged and counted), and a periodic one at the control rate
(which also ages the state). The outputs are computed from that state *and* the current
message, so a controller tick at the same instant as the update already sees a message that
arrived just before it (no extra tick of delay), and the values are never NaN: before the
first accepted message they are the robot's nominal standing state. (Judging and logging are
`lcm_gated.GatedReceiver`'s, which the robot's `CommandApplier` shares.)

Outputs: the raw sensors, `measured_imu` ([f_S; ω_S]), `measured_joint_positions`,
`measured_joint_velocities` and `measured_joint_torques` (what the controller side's state
estimator reads, `estimation: !Filter`); `estimated_state` ([q; v]: the robot's own base
estimate, which a robot sends with `has_base_estimate`; with `needs_base_estimate` a message
without one is rejected as `no_base_estimate`), `foot_contacts` (model.legs order) and
`safety` = [mode, state age s (−1 before the first message), utime of the state in use,
messages accepted, one count per `REJECT_KINDS`]. Each rejection kind is logged the
first time it happens; mode changes are logged too (the last mode is discrete state).
"""

from __future__ import annotations

import logging

import numpy as np

from alma.robot.model import RobotModel
from alma.robot.sensor_models import STANDARD_GRAVITY
from alma.station.lcm.codec import Rejection, RobotState, decode_state
from alma.station.lcm.gated import GatedReceiver
from alma.station.lcm.lcmtypes import controller_status_t, robot_state_t
from alma.station.lcm.safety import REJECT_KINDS, GateBook

log = logging.getLogger("alma.lcm")

SAFETY_MODE, SAFETY_AGE, SAFETY_STATE_UTIME, SAFETY_ACCEPTED, SAFETY_REJECTS = 0, 1, 2, 3, 4
SAFETY_SIZE = SAFETY_REJECTS + len(REJECT_KINDS)

RUNNING = controller_status_t.MODE_RUNNING
DAMPING_STALE = controller_status_t.MODE_DAMPING_STALE
DAMPING_SEQUENCE = controller_status_t.MODE_DAMPING_SEQUENCE
MODE_NAMES = {
    RUNNING: "running",
    DAMPING_STALE: "damping (stale state)",
    DAMPING_SEQUENCE: "damping (state out of sequence)",
}


def decode_state_needing_base(msg, model: RobotModel):
    """`decode_state`, rejecting a message without the robot's own base estimate."""
    decoded = decode_state(msg, model)
    if isinstance(decoded, RobotState) and not decoded.has_base_estimate:
        return Rejection("no_base_estimate", "the robot sent no base pose and twist")
    return decoded


class StateReceiver(GatedReceiver):
    def __init__(
        self,
        model: RobotModel,
        period: float,
        max_state_age: float,
        channel: str = "",
        needs_base_estimate: bool = True,
    ):
        super().__init__(
            "state_receiver",
            model,
            robot_state_t,
            decode_state_needing_base if needs_base_estimate else decode_state,
            max_state_age,
            "state",
            channel,
            log,
        )
        self._x = self.DeclareDiscreteState(np.concatenate([model.q_nominal, np.zeros(model.nv)]))
        self._tau = self.DeclareDiscreteState(model.n_joints)
        self._contacts = self.DeclareDiscreteState(np.ones(len(model.legs)))
        self._utime = self.DeclareDiscreteState(1)
        self._imu = self.DeclareDiscreteState(np.array([0.0, 0.0, STANDARD_GRAVITY, 0, 0, 0]))
        self._last_mode = self.DeclareDiscreteState([-1.0])  # (the log's: none yet)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareForcedDiscreteUpdateEvent(self._update)
        n = model.nq + model.nv
        qj, vj = model.joint_q_indices, model.joint_v_indices
        self.DeclareVectorOutputPort(
            "estimated_state", n, lambda c, out: out.SetFromVector(self._evaluate(c)[2])
        )
        self.DeclareVectorOutputPort(
            "measured_joint_torques",
            model.n_joints,
            lambda c, out: out.SetFromVector(self._evaluate(c)[3]),
        )
        self.DeclareVectorOutputPort(
            "measured_imu", 6, lambda c, out: out.SetFromVector(self._evaluate(c)[6])
        )
        self.DeclareVectorOutputPort(
            "measured_joint_positions",
            model.n_joints,
            lambda c, out: out.SetFromVector(self._evaluate(c)[2][: model.nq][qj]),
        )
        self.DeclareVectorOutputPort(
            "measured_joint_velocities",
            model.n_joints,
            lambda c, out: out.SetFromVector(self._evaluate(c)[2][model.nq :][vj]),
        )
        self.DeclareVectorOutputPort(
            "foot_contacts", len(model.legs), lambda c, out: out.SetFromVector(self._evaluate(c)[4])
        )
        self.DeclareVectorOutputPort(
            "safety", SAFETY_SIZE, lambda c, out: out.SetFromVector(self._safety(c))
        )

    def _values(self, context, book, verdict, decoded):
        """(x, τ, contacts, utime, imu): `_evaluate` returns (book, verdict, x, τ, contacts,
        utime, imu, decoded)."""
        if verdict is not None and verdict.accepted:
            d = decoded
            return d.x, d.joint_torques, d.foot_contacts, float(d.utime), d.imu
        ds = context.get_discrete_state()
        return (
            ds.get_value(self._x).copy(),
            ds.get_value(self._tau).copy(),
            ds.get_value(self._contacts).copy(),
            float(ds.get_value(self._utime)[0]),
            ds.get_value(self._imu).copy(),
        )

    def mode(self, book: GateBook, t: float) -> int:
        if book.stale(t, self._max_age):
            return DAMPING_STALE
        return DAMPING_SEQUENCE if book.sequence_fault else RUNNING

    def _safety(self, context) -> np.ndarray:
        book, _, _, _, _, utime, _, _ = self._evaluate(context)
        t = context.get_time()
        return np.array(
            [self.mode(book, t), book.age(t), utime, book.accepted, *book.rejects], dtype=float
        )

    def _update(self, context, state):
        book, verdict, x, tau, contacts, utime, imu, decoded = self._evaluate(context)
        self._record(state, book, verdict, decoded)
        if verdict is not None and verdict.accepted:
            state.get_mutable_vector(self._x).SetFromVector(x)
            state.get_mutable_vector(self._tau).SetFromVector(tau)
            state.get_mutable_vector(self._contacts).SetFromVector(contacts)
            state.get_mutable_vector(self._utime).SetFromVector([utime])
            state.get_mutable_vector(self._imu).SetFromVector(imu)
        mode = self.mode(book, context.get_time())
        last = state.get_mutable_vector(self._last_mode)
        if mode != last.GetAtIndex(0):
            level = logging.INFO if mode == RUNNING else logging.WARNING
            log.log(level, "controller t=%.3f s: %s", context.get_time(), MODE_NAMES[mode])
            last.SetAtIndex(0, float(mode))
