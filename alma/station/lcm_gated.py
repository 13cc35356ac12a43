"""`GatedReceiver`: what both ends' receiving systems share — the controller's `StateReceiver`
and the robot's `CommandApplier`.

Each has an `lcm_message` input (the `Received` value of an `LcmSubscriberSystem` with
`TaggedSerializer`) and the gate's book in discrete state. `_evaluate` judges the current
message once per (message, book, time): it decodes a message the book has not seen
(`decode_received`), passes it through the gate (`lcm_safety.gate`) and returns
`(book, verdict, *values, decoded)`, where the subclass's `_values` computes what it
outputs from that verdict. Outputs and updates all read that one cached judgement.
`_record` stores the new book and logs each rejection kind the first time it happens.
"""

from __future__ import annotations

import logging

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from alma.robot.model import RobotModel
from alma.station.lcm_codec import Rejection
from alma.station.lcm_safety import GateBook, Verdict, gate
from alma.station.lcm_serializer import Received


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
        self._logged: set[str] = set()
        self._memo: tuple | None = None
        self._message = self.DeclareAbstractInputPort("lcm_message", AbstractValue.Make(Received()))
        self._book = self.DeclareDiscreteState(GateBook().to_vector())

    def _values(self, context, book: GateBook, verdict: Verdict | None, decoded) -> tuple:
        """What the subclass outputs, given this judgement of the current message."""
        raise NotImplementedError

    def _evaluate(self, context) -> tuple:
        """(book, verdict, *values, decoded) after judging the current message."""
        received = self._message.Eval(context)
        stored = context.get_discrete_state(self._book).get_value()
        t = context.get_time()
        key = (received.tag, stored.tobytes(), t)
        if self._memo is not None and self._memo[0] == key:
            return self._memo[1]
        book = GateBook.from_vector(stored)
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
        result = (book, verdict, *self._values(context, book, verdict, decoded), decoded)
        self._memo = (key, result)
        return result

    def _record(self, state, book: GateBook, verdict: Verdict | None, decoded) -> None:
        """Stores the book; logs the verdict's rejection kind if it is the first of its kind."""
        state.get_mutable_vector(self._book).SetFromVector(book.to_vector())
        if verdict is not None and verdict.kind is not None and verdict.kind not in self._logged:
            self._logged.add(verdict.kind)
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
