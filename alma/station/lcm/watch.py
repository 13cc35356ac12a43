"""robot-sim's bookkeeping of the loop: when each state went out (`SendTimes`, the state
publisher's serializer) and which commands came back, with the latency they report
(`CommandWatch`). The latency is "state sent → its command back on the robot" in wall time."""

from __future__ import annotations

import struct

from pydrake.systems.lcm import PySerializer

from alma.station.lcm.lcmtypes import joint_command_t, robot_state_t

_COMMAND_FINGERPRINT = joint_command_t._get_packed_fingerprint()
SEND_TIMES_KEPT = 64  # states whose send times are kept (a command names a recent one)
MAX_LATENCY_SAMPLES = 1_000_000


class SendTimes(PySerializer):
    """The state publisher's serializer: notes the wall time each state goes out (it is
    serialized right before it is published), by its utime, for the last SEND_TIMES_KEPT states."""

    def __init__(self, wall):
        super().__init__(robot_state_t)
        self._wall = wall
        self._times: dict[int, float] = {}
        self.newest = -1  # the newest state's utime

    def __repr__(self):
        return "SendTimes(robot_state_t)"

    def Serialize(self, abstract_value):
        data = super().Serialize(abstract_value)
        times = self._times
        utime = abstract_value.get_value().utime
        times.setdefault(utime, self._wall())  # (a resend keeps the first)
        self.newest = max(self.newest, utime)
        if len(times) > SEND_TIMES_KEPT:
            del times[next(iter(times))]  # (dicts keep insertion order: the oldest)
        return data

    def get(self, utime: int) -> float | None:
        return self._times.get(utime)


class CommandWatch:
    """Notices command messages as they arrive, and the loop latency they report."""

    def __init__(self, lcm, channel: str, sent: SendTimes, wall):
        self._sent = sent
        self._wall = wall
        self.new = False
        self.count = 0
        self.data: bytes | None = None
        self.latencies_s: list[float] = []
        self.answered = -1  # the newest state utime a command named
        lcm.Subscribe(channel, self._handle)

    def _handle(self, data: bytes) -> None:
        self.count += 1
        self.new = True
        self.data = bytes(data)
        if len(data) >= 32 and data[:8] == _COMMAND_FINGERPRINT:
            state_utime = struct.unpack(">q", data[16:24])[0]  # (bytes 16:24: state_utime)
            self.answered = max(self.answered, state_utime)
            sent = self._sent.get(state_utime)
            if sent is not None and len(self.latencies_s) < MAX_LATENCY_SAMPLES:
                self.latencies_s.append(self._wall() - sent)

    def take(self) -> bool:
        new, self.new = self.new, False
        return new
