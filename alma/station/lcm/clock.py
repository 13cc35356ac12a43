"""`MessageClock`: the controller's context clock, driven by the robot's state messages.

Plain logic, no Drake. The clock starts at 0 with the first state message and then follows
the messages' `utime`: a message stamped Δ later than the anchor moves the clock to the
control tick at or just before anchor time + Δ (ticks are n·period, exactly the times of
Drake's periodic events). So the controller ticks once per state message at the robot's
rate, and its scripted references run on the robot's time.

Two exceptions keep the controller alive and honest when messages misbehave:
- *silence*: after `fallback_s` of wall-clock time without a message the clock runs on the
  wall clock from the last message, so the state's age grows, the receiver switches to
  damping and commands (damping ones) keep flowing;
- *discontinuity*: a message more than `resync_s` away from the clock (the robot restarted,
  paused or jumped — or the controller fell behind, when running every tick it missed would
  only make it later), or the first message after silence if it is not ahead of the clock,
  re-anchors the clock one tick ahead instead of jumping back or racing forward.
"""

from __future__ import annotations

import math


class MessageClock:
    def __init__(self, period: float, fallback_s: float, resync_s: float):
        if not (period > 0 and fallback_s > 0 and resync_s > 0):
            raise ValueError("MessageClock: period, fallback_s and resync_s must be > 0")
        self.period = float(period)
        self.fallback_s = float(fallback_s)
        self.resync_s = float(resync_s)
        self.tick = 0  # the clock is at tick · period
        self._anchor: tuple[float, int] | None = None  # (clock time, utime) of the anchor message
        self._last: tuple[float, float] | None = None  # (clock time, wall time) of the last message
        self._silent = False
        self.resyncs = 0
        self.fallback_ticks = 0

    @property
    def t(self) -> float:
        return self.tick * self.period

    @property
    def started(self) -> bool:
        return self._anchor is not None

    def start(self, utime: int, wall: float) -> None:
        """The first state message: the clock reads 0 at its utime."""
        self.tick = 0
        self._anchor = (0.0, int(utime))
        self._last = (0.0, float(wall))
        self._silent = False

    def on_message(self, utime: int, wall: float) -> int | None:
        """A new state message arrived at `wall`; returns the tick to advance to, or None."""
        if self._anchor is None:
            raise RuntimeError("MessageClock.on_message before start()")
        t_anchor, u_anchor = self._anchor
        t_msg = t_anchor + (int(utime) - u_anchor) * 1e-6
        jumped = abs(t_msg - self.t) > self.resync_s
        behind_after_silence = self._silent and t_msg <= self.t
        if jumped or behind_after_silence:
            self.resyncs += 1
            target = self.tick + 1
            self._anchor = (target * self.period, int(utime))
            t_msg = target * self.period
        else:
            target = self._tick_at(t_msg)
        self._last = (t_msg, float(wall))
        self._silent = False
        return self._advance(target)

    def on_silence(self, wall: float) -> int | None:
        """No message since the last one; past `fallback_s`, the clock runs on the wall clock."""
        if self._last is None:
            return None
        t_last, wall_last = self._last
        quiet = float(wall) - wall_last
        if quiet <= self.fallback_s:
            return None
        self._silent = True
        target = self._advance(self._tick_at(t_last + quiet))
        if target is not None:
            self.fallback_ticks += target - self.tick
        return target

    def next_wall_deadline(self) -> float:
        """Wall time after which `on_silence` would move the clock (for a blocking wait)."""
        if self._last is None:
            return math.inf
        t_last, wall_last = self._last
        if not self._silent:
            return wall_last + self.fallback_s
        # Already on the wall clock: the next tick is due when the wall reaches it.
        return wall_last + (self.tick + 1) * self.period - t_last

    def commit(self, tick: int) -> None:
        """The loop advanced the controller to `tick`."""
        self.tick = tick

    def _tick_at(self, t: float) -> int:
        return int(math.floor(t / self.period + 1e-6))

    def _advance(self, target: int) -> int | None:
        return target if target > self.tick else None
