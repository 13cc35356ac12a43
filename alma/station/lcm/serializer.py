"""`TaggedSerializer`: the LCM subscribers' serializer, which never throws on bad bytes.

Drake's `PySerializer` raises inside `LcmSubscriberSystem`'s update when the bytes on a
channel are not the expected type, which would stop the simulator. This one stores a
`Received(tag, message, error)` instead: `tag` is the CRC-32 of the bytes (so the same
message read twice is recognisably the same), `message` the decoded message or None, and
`error` why decoding failed. The receiving systems reject undecodable messages and count
them like any other malformed message.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

from pydrake.common.value import AbstractValue
from pydrake.systems.lcm import PySerializer

from alma.station.lcm.safety import NO_TAG


@dataclass(frozen=True)
class Received:
    tag: float = NO_TAG  # CRC-32 of the message bytes; NO_TAG before any message
    message: object = None  # the decoded message, or None
    error: str = ""  # why the bytes did not decode

    # Drake copies abstract values (state, cache) by deep copy; a received message is never
    # modified, so copies share it (a deep copy of a 400-element message costs ~0.2 ms).
    def __copy__(self):
        return self

    def __deepcopy__(self, memo):
        return self


def message_tag(data: bytes) -> float:
    return float(zlib.crc32(data))


class TaggedSerializer(PySerializer):
    def __init__(self, lcm_type):
        super().__init__(lcm_type)
        self._type = lcm_type

    def __repr__(self):
        return f"TaggedSerializer({self._type.__name__})"

    def CreateDefaultValue(self):
        return AbstractValue.Make(Received())

    def Deserialize(self, buffer, abstract_value):
        data = bytes(buffer)
        try:
            received = Received(message_tag(data), self._type.decode(data))
        except Exception as e:  # noqa: BLE001 - any decoding failure is a malformed message
            received = Received(message_tag(data), None, f"{type(e).__name__}: {e}")
        abstract_value.set_value(received)

    def Serialize(self, abstract_value):
        raise TypeError("TaggedSerializer is for subscribers; publish with PySerializer")
