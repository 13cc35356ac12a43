"""The message gate both ends of the LCM link use: which message to trust, and when to damp.

Plain logic over a small book (`GateBook`), no Drake systems. Each message carries a tag
(a checksum of its bytes, so a re-read or re-delivered message is not new) and a sequence
number. A new message is

- rejected with its decoding `Rejection` kind when malformed;
- rejected as `out_of_sequence` when its sequence number is not above the last accepted
  one — unless the stream is stale, when it starts a new stream (the other side restarted);
- otherwise accepted, which restamps `t_accept`.

The gate is *stale* before the first accepted message and whenever the last one was
accepted more than `max_age` ago (on the receiver's clock). Both ends turn stale into
damping; the controller also damps while its last message was out of sequence. Both recover
on the next accepted message.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

REJECT_KINDS = (
    "undecodable",
    "wrong_size",
    "unknown_name",
    "duplicate_name",
    "non_finite",
    "bad_quaternion",
    "bad_mode",
    "out_of_sequence",
    "no_base_estimate",
)
OUT_OF_SEQUENCE = "out_of_sequence"
NO_TAG = -1.0


@dataclass(frozen=True)
class GateBook:
    """What the gate remembers; `to_vector`/`from_vector` keep it in a Drake discrete state."""

    tag: float = NO_TAG  # checksum of the last message seen (any verdict)
    accepted: int = 0  # messages accepted so far
    last_seq: int = 0  # sequence number of the last accepted message
    t_accept: float = 0.0  # receiver clock (s) when it was accepted
    sequence_fault: bool = False  # the last new message was out of sequence
    rejects: tuple[int, ...] = field(default_factory=lambda: (0,) * len(REJECT_KINDS))

    SIZE = 5 + len(REJECT_KINDS)

    def to_vector(self) -> np.ndarray:
        return np.array(
            [
                self.tag,
                self.accepted,
                self.last_seq,
                self.t_accept,
                float(self.sequence_fault),
                *self.rejects,
            ],
            dtype=float,
        )

    @classmethod
    def from_vector(cls, v) -> GateBook:
        v = np.asarray(v, float)
        return cls(
            float(v[0]),
            int(v[1]),
            int(v[2]),
            float(v[3]),
            bool(v[4] > 0.5),
            tuple(int(c) for c in v[5 : 5 + len(REJECT_KINDS)]),
        )

    def stale(self, t: float, max_age: float) -> bool:
        return self.accepted == 0 or t - self.t_accept > max_age

    def age(self, t: float) -> float:
        """Seconds since the last accepted message; -1 before the first one."""
        return max(0.0, t - self.t_accept) if self.accepted else -1.0

    def reject_counts(self) -> dict[str, int]:
        return dict(zip(REJECT_KINDS, self.rejects))


@dataclass(frozen=True)
class Verdict:
    new: bool  # the message was not seen before
    accepted: bool
    kind: str | None = None  # the rejection kind when rejected


NOT_NEW = Verdict(new=False, accepted=False)


def gate(
    book: GateBook, tag: float, seq: int, rejection_kind: str | None, t: float, max_age: float
) -> tuple[GateBook, Verdict]:
    """Judges the latest message (`tag`, `seq`, decoding verdict) at receiver time `t`."""
    if tag == book.tag or tag == NO_TAG:
        return book, NOT_NEW
    kind = rejection_kind
    if kind is None and book.accepted and seq <= book.last_seq and not book.stale(t, max_age):
        kind = OUT_OF_SEQUENCE
    if kind is not None:
        counts = list(book.rejects)
        counts[REJECT_KINDS.index(kind)] += 1
        fault = True if kind == OUT_OF_SEQUENCE else book.sequence_fault
        return replace(book, tag=tag, rejects=tuple(counts), sequence_fault=fault), Verdict(
            True, False, kind
        )
    return (
        replace(
            book,
            tag=tag,
            accepted=book.accepted + 1,
            last_seq=int(seq),
            t_accept=float(t),
            sequence_fault=False,
        ),
        Verdict(True, True),
    )
