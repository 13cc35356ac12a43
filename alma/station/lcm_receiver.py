"""`StateReceiver`: robot state messages → the station's controller-facing outputs.

Input `lcm_message` is the `Received` value of an `LcmSubscriberSystem` (with
`TaggedSerializer`) on the state channel. An update passes the latest message through the
gate (`lcm_safety.gate`) and keeps the last accepted state, the book and the counters in
discrete state; it is a forced update, which `lcm_loop.ControllerLoop` runs as each message
arrives (so every message is judged and counted), and a periodic one at the control rate
(which also ages the state). The outputs are computed from that state *and* the current
message, so a controller tick at the same instant as the update already sees a message that
arrived just before it (no extra tick of delay), and the values are never NaN: before the
first accepted message they are the robot's nominal standing state.

Outputs: `estimated_state` ([q; v]), `measured_joint_torques`, `foot_contacts` (model.legs
order) and `safety` = [mode, state age s (−1 before the first message), utime of the state
in use, messages accepted, one count per `REJECT_KINDS`]. Each rejection kind is logged the
first time it happens; mode changes are logged too.
"""

from __future__ import annotations

import logging

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from alma.robot.model import RobotModel
from alma.station.lcm_codec import Rejection, RobotState, decode_state
from alma.station.lcm_safety import REJECT_KINDS, GateBook, gate
from alma.station.lcm_serializer import Received
from alma.station.lcmtypes import controller_status_t, robot_state_t

log = logging.getLogger("alma.lcm")

SAFETY_MODE, SAFETY_AGE, SAFETY_STATE_UTIME, SAFETY_ACCEPTED, SAFETY_REJECTS = 0, 1, 2, 3, 4
SAFETY_SIZE = SAFETY_REJECTS + len(REJECT_KINDS)

RUNNING = controller_status_t.MODE_RUNNING
DAMPING_STALE = controller_status_t.MODE_DAMPING_STALE
DAMPING_SEQUENCE = controller_status_t.MODE_DAMPING_SEQUENCE
MODE_NAMES = {RUNNING: "running", DAMPING_STALE: "damping (stale state)",
              DAMPING_SEQUENCE: "damping (state out of sequence)"}


def decode_received(received: Received, model: RobotModel) -> RobotState | Rejection | None:
    """The received value as a validated state, a rejection, or None when there is none yet."""
    if received.message is None:
        return Rejection("undecodable", received.error) if received.error else None
    if not isinstance(received.message, robot_state_t):
        return Rejection("undecodable", f"not a robot_state_t: {type(received.message).__name__}")
    return decode_state(received.message, model)


class StateReceiver(LeafSystem):
    def __init__(self, model: RobotModel, period: float, max_state_age: float, channel: str = ""):
        super().__init__()
        self.set_name("state_receiver")
        self._model = model
        self._max_age = float(max_state_age)
        self._channel = channel
        self._logged: set[str] = set()
        self._last_mode = None
        self._memo: tuple | None = None
        self._message = self.DeclareAbstractInputPort("lcm_message", AbstractValue.Make(Received()))
        x0 = np.concatenate([model.q_nominal, np.zeros(model.nv)])
        self._book = self.DeclareDiscreteState(GateBook().to_vector())
        self._x = self.DeclareDiscreteState(x0)
        self._tau = self.DeclareDiscreteState(model.n_joints)
        self._contacts = self.DeclareDiscreteState(np.ones(len(model.legs)))
        self._utime = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareForcedDiscreteUpdateEvent(self._update)
        n = model.nq + model.nv
        self.DeclareVectorOutputPort("estimated_state", n, lambda c, out: out.SetFromVector(self._evaluate(c)[2]))
        self.DeclareVectorOutputPort("measured_joint_torques", model.n_joints,
                                     lambda c, out: out.SetFromVector(self._evaluate(c)[3]))
        self.DeclareVectorOutputPort("foot_contacts", len(model.legs),
                                     lambda c, out: out.SetFromVector(self._evaluate(c)[4]))
        self.DeclareVectorOutputPort("safety", SAFETY_SIZE, lambda c, out: out.SetFromVector(self._safety(c)))

    def _evaluate(self, context):
        """(book, verdict, x, τ, contacts, utime, decoded) after judging the current message."""
        received = self._message.Eval(context)
        stored = context.get_discrete_state(self._book).get_value()
        t = context.get_time()
        key = (received.tag, stored.tobytes(), t)
        if self._memo is not None and self._memo[0] == key:
            return self._memo[1]
        book = GateBook.from_vector(stored)
        decoded = decode_received(received, self._model) if received.tag != book.tag else None
        kind = decoded.kind if isinstance(decoded, Rejection) else None
        seq = decoded.seq if isinstance(decoded, RobotState) else 0
        book, verdict = gate(book, received.tag, seq, kind, t, self._max_age) if decoded is not None else (book, None)
        if verdict is not None and verdict.accepted:
            values = (decoded.x, decoded.joint_torques, decoded.foot_contacts, float(decoded.utime))
        else:
            ds = context.get_discrete_state()
            values = (ds.get_value(self._x).copy(), ds.get_value(self._tau).copy(),
                      ds.get_value(self._contacts).copy(), float(ds.get_value(self._utime)[0]))
        result = (book, verdict, *values, decoded)
        self._memo = (key, result)
        return result

    def mode(self, book: GateBook, t: float) -> int:
        if book.stale(t, self._max_age):
            return DAMPING_STALE
        return DAMPING_SEQUENCE if book.sequence_fault else RUNNING

    def _safety(self, context) -> np.ndarray:
        book, _, _, _, _, utime, _ = self._evaluate(context)
        t = context.get_time()
        return np.array([self.mode(book, t), book.age(t), utime, book.accepted, *book.rejects], dtype=float)

    def _update(self, context, state):
        book, verdict, x, tau, contacts, utime, decoded = self._evaluate(context)
        state.get_mutable_vector(self._book).SetFromVector(book.to_vector())
        if verdict is not None and verdict.accepted:
            state.get_mutable_vector(self._x).SetFromVector(x)
            state.get_mutable_vector(self._tau).SetFromVector(tau)
            state.get_mutable_vector(self._contacts).SetFromVector(contacts)
            state.get_mutable_vector(self._utime).SetFromVector([utime])
        if verdict is not None and verdict.kind is not None and verdict.kind not in self._logged:
            self._logged.add(verdict.kind)
            detail = decoded.detail if isinstance(decoded, Rejection) else "sequence number not increasing"
            log.warning("state%s rejected (%s): %s; further %s rejections are only counted",
                        f" on {self._channel}" if self._channel else "", verdict.kind, detail, verdict.kind)
        mode = self.mode(book, context.get_time())
        if mode != self._last_mode:
            level = logging.INFO if mode == RUNNING else logging.WARNING
            log.log(level, "controller t=%.3f s: %s", context.get_time(), MODE_NAMES[mode])
            self._last_mode = mode
