"""`GatedReceiver`: what both ends' receiving systems share — the controller's `StateReceiver`
and the robot's `CommandApplier`.

Each has an `lcm_message` input (the `Received` value of an `LcmSubscriberSystem` with
`TaggedSerializer`) and the gate's book in discrete state. `_evaluate` judges the current
message once per Context state: it decodes a message the book has not seen
(`decode_received`), passes it through the gate (`lcm_safety.gate`) and returns
`(book, verdict, *values, decoded)`, where the subclass's `_values` computes what it
outputs from that verdict. Outputs and updates all read that one judgement, a Drake cache
entry of the Context (invalidated by any change of its inputs, state or time), so nothing of a
run is kept on the system. `_record` stores the new book and logs each rejection kind the first
time it happens (the book's count of that kind going from 0 to 1).
"""

from __future__ import annotations

import logging

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from alma.robot.model import RobotModel
from alma.station.lcm.codec import Rejection
from alma.station.lcm.safety import REJECT_KINDS, GateBook, Verdict, gate
from alma.station.lcm.serializer import Received


def decode_received(received: Received, lcm_type, decode, model: RobotModel):
    """The received value as `decode(message, model)` (a validated message or a `Rejection`),
    a `Rejection` when it is undecodable or not an `lcm_type`, or None when there is none yet."""
    if received.message is None:
        return Rejection("undecodable", received.error) if received.error else None
    if not isinstance(received.message, lcm_type):
        return Rejection(
            "undecodable", f"not a {lcm_type.__name__}: {type(received.message).__name__}"
        )
    return decode(received.message, model)


class GatedReceiver(LeafSystem):
    def __init__(
        self,
        name: str,
        model: RobotModel,
        lcm_type,
        decode,
        max_age: float,
        what: str,
        channel: str,
        log: logging.Logger,
    ):
        """`decode(message, model)` validates an `lcm_type` message; a message is stale after
        `max_age` s; `what` ("state", "command") and `channel` name it in the log."""
        super().__init__()
        self.set_name(name)
        self._model = model
        self._type = lcm_type
        self._decode = decode
        self._max_age = float(max_age)
        self._what = what
        self._channel = channel
        self._log = log
        self._message = self.DeclareAbstractInputPort("lcm_message", AbstractValue.Make(Received()))
        self._book = self.DeclareDiscreteState(GateBook().to_vector())
        self._judgement = self.DeclareCacheEntry(
            "the current message's judgement",
            ValueProducer(
                allocate=AbstractValue.Make(()).Clone,
                calc=lambda context, value: value.set_value(self._judge(context)),
            ),
            {self.all_sources_ticket()},
        )

    def _values(self, context, book: GateBook, verdict: Verdict | None, decoded) -> tuple:
        """What the subclass outputs, given this judgement of the current message."""
        raise NotImplementedError

    def _evaluate(self, context) -> tuple:
        """(book, verdict, *values, decoded) after judging the current message (cached)."""
        return self._judgement.Eval(context)

    def _judge(self, context) -> tuple:
        received = self._message.Eval(context)
        t = context.get_time()
        book = GateBook.from_vector(context.get_discrete_state(self._book).get_value())
        decoded = (
            decode_received(received, self._type, self._decode, self._model)
            if received.tag != book.tag
            else None
        )
        verdict = None
        if decoded is not None:
            kind = decoded.kind if isinstance(decoded, Rejection) else None
            book, verdict = gate(
                book, received.tag, 0 if kind else decoded.seq, kind, t, self._max_age
            )
        return (book, verdict, *self._values(context, book, verdict, decoded), decoded)

    def _record(self, state, book: GateBook, verdict: Verdict | None, decoded) -> None:
        """Stores the book; logs the verdict's rejection kind if it is the first of its kind."""
        state.get_mutable_vector(self._book).SetFromVector(book.to_vector())
        if (
            verdict is not None
            and verdict.kind is not None
            and book.rejects[REJECT_KINDS.index(verdict.kind)] == 1
        ):
            detail = (
                decoded.detail
                if isinstance(decoded, Rejection)
                else "sequence number not increasing"
            )
            self._log.warning(
                "%s%s rejected (%s): %s; further %s rejections are only counted",
                self._what,
                f" on {self._channel}" if self._channel else "",
                verdict.kind,
                detail,
                verdict.kind,
            )
