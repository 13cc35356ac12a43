"""`LossyRelay`: forwards LCM channels with injected faults — a bad link, for testing.

The robot and the controller talk through it when they use different channel prefixes:
robot `R_STATE` → relay → controller `C_STATE`, controller `C_COMMAND` → relay → robot
`R_COMMAND` (and `C_STATUS` stays as it is). Per direction it drops a seeded random
fraction of the messages, or all of them while `hold[direction]` is set, and `inject`
puts arbitrary bytes on a channel (malformed messages).

It works on any object with `Subscribe(channel, handler)` and `Publish(channel, data)` —
a `DrakeLcm` (in-process, `memq://`), or `PythonLcm` below, which wraps the `lcm` package's
LCM for use from a thread.
"""

from __future__ import annotations

import os
import random
import threading


class LossyRelay:
    def __init__(
        self,
        lcm,
        robot_prefix: str,
        controller_prefix: str,
        drop_state: float = 0.0,
        drop_command: float = 0.0,
        seed: int = 0,
    ):
        self._lcm = lcm
        self._rng = random.Random(seed)
        self.drop = {"state": float(drop_state), "command": float(drop_command)}
        self.hold = {"state": False, "command": False}
        self.forwarded = {"state": 0, "command": 0}
        self.dropped = {"state": 0, "command": 0}
        self._routes = {
            "state": (f"{robot_prefix}STATE", f"{controller_prefix}STATE"),
            "command": (f"{controller_prefix}COMMAND", f"{robot_prefix}COMMAND"),
        }
        for direction, (source, _) in self._routes.items():
            lcm.Subscribe(source, lambda data, d=direction: self._forward(d, data))

    def _forward(self, direction: str, data: bytes) -> None:
        if self.hold[direction] or self._rng.random() < self.drop[direction]:
            self.dropped[direction] += 1
            return
        self.forwarded[direction] += 1
        self._lcm.Publish(self._routes[direction][1], bytes(data))

    def inject(self, direction: str, data: bytes) -> None:
        """Publishes `data` where the relay's `direction` messages arrive."""
        self._lcm.Publish(self._routes[direction][1], bytes(data))


class PythonLcm:
    """The `lcm` package's LCM behind the DrakeLcm-like interface, handled on a thread — at
    SCHED_FIFO `rt_priority` where allowed, so a relay is no slower a link than the processes."""

    def __init__(self, url: str, rt_priority: int | None = None):
        import lcm

        self._lcm = lcm.LCM(url)
        self._rt_priority = rt_priority
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def Subscribe(self, channel: str, handler) -> None:  # noqa: N802 - DrakeLcm's spelling
        self._lcm.subscribe(channel, lambda _channel, data: handler(data))

    def Publish(self, channel: str, data: bytes) -> None:  # noqa: N802
        self._lcm.publish(channel, data)

    def start(self) -> PythonLcm:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)

    def _run(self) -> None:
        if self._rt_priority is not None:
            try:
                os.sched_setscheduler(
                    0, os.SCHED_FIFO, os.sched_param(self._rt_priority)
                )  # this thread
            except (PermissionError, OSError, AttributeError):
                pass  # a normal-priority relay
        while not self._stop.is_set():
            self._lcm.handle_timeout(20)
