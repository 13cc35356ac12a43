"""`ControllerLoop`: runs the controller diagram on an LCM station, clocked by the robot.

The diagram is the one `alma.diagram.build(scenario, backend="lcm")` returns — the same
controller as in simulation, with the LCM station in place of the plant. The loop

1. waits for the robot's first valid state message and initializes the simulator on it at
   t = 0 (so the controller's initial capture sees the real robot);
2. then, as each state message arrives (inside its LCM handler, which runs after the
   subscriber's), copies it into the subscriber and has the receiver judge it (forced
   events), so every message is checked and counted; when a message maps to a new control
   tick (`MessageClock`), advances the context there,
   runs the events due at that instant (the receiver and the controller tick), and publishes
   the command at once (a forced publish) — one state, one tick, one command — and the
   status every `STATUS_EVERY` ticks and whenever the safety mode changes;
3. keeps ticking on the wall clock when messages stop (the receiver then reports stale
   state and the commands turn to damping), and publishes a damping command when it ends.

It runs in real time because the robot does; it never sleeps on its own. `wall` is
injectable so tests can run robot and controller in lock step on one `memq://` LCM; with
`lcm.lockstep` (two processes in simulated time, `alma robot-sim --lockstep`) the wall clock is
the newest state's stamp (`StampClock`), so the loop never ticks on silence, and
`LOCKSTEP_SILENCE_S` of real time without a state ends it.
"""

from __future__ import annotations

import gc
import logging
import math
import struct
import time
from dataclasses import dataclass, field

import numpy as np

from alma.station.lcm.clock import MessageClock
from alma.station.lcm.codec import Rejection, command_message, damping_gains, decode_state
from alma.station.lcm.lcmtypes import joint_command_t, robot_state_t
from alma.station.lcm.receiver import RUNNING, SAFETY_ACCEPTED, SAFETY_MODE, SAFETY_REJECTS
from alma.station.lcm.safety import REJECT_KINDS

log = logging.getLogger("alma.lcm")

_STATE_FINGERPRINT = robot_state_t._get_packed_fingerprint()
STATUS_EVERY = 4  # ticks per status message (100 Hz at 400 Hz), plus one at every mode change
RESYNC_TICKS = 4.5  # a state this far (in control periods) from the clock re-anchors it
STOP_REPEATS = 3  # damping commands sent when the controller ends
LOCKSTEP_SILENCE_S = 30.0  # lock step: real seconds without a state message end the run


class LcmTimeout(RuntimeError):
    """No usable state message arrived in time; the message says what to check."""


class StateWatch:
    """The loop's own view of the state channel: when the newest message arrived and its stamp.

    It reads only the header (fingerprint, utime) — the station decodes and judges the
    message, through `on_message`, called for every message after the subscriber got it
    (LCM calls a channel's handlers in the order they subscribed; the station's came first).
    """

    def __init__(self, lcm, channel: str, wall):
        self._wall = wall
        self.count = 0
        self.new = False
        self.utime: int | None = None
        self.data: bytes | None = None
        self.wall_time = 0.0
        self.on_message = None
        lcm.Subscribe(channel, self._handle)

    def _handle(self, data: bytes) -> None:
        self.count += 1
        self.data = bytes(data)
        self.new = True
        self.wall_time = self._wall()
        if len(data) >= 24 and data[:8] == _STATE_FINGERPRINT:
            self.utime = struct.unpack(">q", data[8:16])[0]
        else:
            self.utime = None  # undecodable: it cannot move the clock
        if self.on_message is not None:
            self.on_message()

    def take(self) -> bool:
        new, self.new = self.new, False
        return new


class StampClock:
    """Lock step's wall clock: the newest state message's stamp (s). Subscribed before the
    loop's `StateWatch`, so a message's handler there already reads its own stamp."""

    def __init__(self, lcm, channel: str):
        self.t = 0.0
        self.real = time.monotonic()  # when the newest one arrived (real time)
        lcm.Subscribe(channel, self._handle)

    def _handle(self, data: bytes) -> None:
        if len(data) >= 16 and data[:8] == _STATE_FINGERPRINT:
            self.t = struct.unpack(">q", data[8:16])[0] * 1e-6
            self.real = time.monotonic()

    def __call__(self) -> float:
        return self.t


@dataclass
class LoopStats:
    ticks: int = 0  # control periods run
    commands: int = 0  # commands published (one per loop tick, which may span periods)
    state_messages: int = 0
    damping_ticks: int = 0
    fallback_ticks: int = 0
    resyncs: int = 0
    tick_times_s: list = field(default_factory=list)  # compute time of each loop tick
    command_walls: list = field(default_factory=list)  # wall time of each command published

    def summary(self, rejects: dict[str, int], accepted: int) -> dict:
        times = np.asarray(self.tick_times_s) if self.tick_times_s else np.zeros(1)
        # (the first gap is the robot's start: it waits for the first command)
        gaps = np.diff(self.command_walls[1:]) if len(self.command_walls) > 2 else np.zeros(1)
        out = {
            "lcm_ticks": self.ticks,
            "lcm_commands": self.commands,
            "lcm_state_messages": self.state_messages,
            "lcm_state_accepted": accepted,
            "lcm_damping_ticks": self.damping_ticks,
            "lcm_fallback_ticks": self.fallback_ticks,
            "lcm_resyncs": self.resyncs,
            "lcm_tick_median_ms": float(np.median(times) * 1e3),
            "lcm_tick_p99_ms": float(np.percentile(times, 99) * 1e3),
            "lcm_tick_max_ms": float(times.max() * 1e3),
            "lcm_command_gap_max_ms": float(gaps.max() * 1e3),  # longest wall time between commands
        }
        out.update({f"lcm_rejected_{k}": v for k, v in rejects.items()})
        return out


class ControllerLoop:
    def __init__(self, built, simulator, wall=time.monotonic, blocking: bool = True):
        station = built.station
        if not getattr(station, "is_lcm", False):
            raise ValueError("ControllerLoop needs a diagram built with backend='lcm'")
        self.built = built
        self.station = station
        self.simulator = simulator
        config = station.config
        self.stamps = StampClock(station.lcm, station.channels.state) if config.lockstep else None
        self._wall = wall if self.stamps is None else self.stamps
        self._blocking = blocking
        # Silent for half the state's max age: the clock goes on on the wall clock, so the state
        # turns stale and damping commands flow before the robot's own command timeout fires.
        # More than RESYNC_TICKS from the clock: re-anchor (a few lost messages are not that).
        self.clock = MessageClock(
            station.period,
            fallback_s=config.max_state_age_s / 2,
            resync_s=RESYNC_TICKS * station.period,
        )
        self.watch = StateWatch(station.lcm, station.channels.state, self._wall)
        self.stats = LoopStats()
        self._last_mode = None
        simulator.set_target_realtime_rate(0.0)  # the robot sets the pace
        self._root = simulator.get_mutable_context()
        self._contexts = {
            name: system.GetMyMutableContextFromRoot(self._root)
            for name, system in (
                ("subscriber", station.subscriber),
                ("receiver", station.receiver),
                ("command", station.command_publisher),
                ("status", station.status_publisher),
            )
        }
        self._safety_port = station.diagram.GetOutputPort("lcm_safety")
        self._station_context = station.diagram.GetMyContextFromRoot(self._root)

    # --- start -------------------------------------------------------------------------

    def start(self, timeout_s: float | None = None) -> None:
        """Waits for the first valid state message, then initializes at t = 0 and ticks once."""
        station = self.station
        timeout_s = station.config.first_state_timeout_s if timeout_s is None else timeout_s
        gc.collect()
        gc.freeze()  # the model and the diagram: no collector pause scans them again while ticking
        clock = self._wall if self.stamps is None else time.monotonic  # (lock step: real time)
        deadline = clock() + timeout_s
        reasons: set[str] = set()
        while True:
            self._pump(max(0.0, min(0.1, deadline - clock())))
            if self.watch.take() and self.watch.data is not None:
                reason = self._first_state_problem(self.watch.data)
                if reason is None:
                    break
                if reason not in reasons:
                    log.warning("first state message unusable: %s", reason)
                reasons.add(reason)
            if clock() >= deadline:
                seen = (
                    f"{self.watch.count} unusable message(s) ({'; '.join(sorted(reasons))})"
                    if self.watch.count
                    else "no message"
                )
                raise LcmTimeout(
                    f"no valid robot state on {station.channels.state!r} within {timeout_s:g} s ({seen}) at "
                    f"{station.config.url}; is `alma robot-sim` running with the same --channel-prefix and --lcm-url?"
                )
        self.clock.start(self.watch.utime, self.watch.wall_time)
        self._force_subscriber()
        self._root.SetTime(0.0)
        self.simulator.Initialize()
        self._tick(0)
        self.stats.state_messages += 1
        self.watch.on_message = self._judge

    def _first_state_problem(self, data: bytes) -> str | None:
        try:
            msg = robot_state_t.decode(data)
        except Exception as e:  # noqa: BLE001
            return f"undecodable ({type(e).__name__})"
        decoded = decode_state(msg, self.station.model)
        return f"{decoded.kind}: {decoded.detail}" if isinstance(decoded, Rejection) else None

    # --- run ---------------------------------------------------------------------------

    def poll(self) -> bool:
        """Waits (if blocking) for the next message or the silence deadline; ticks if due.
        Returns True when the controller ticked."""
        wait = self.clock.next_wall_deadline() - self._wall() if self._blocking else 0.0
        self._pump(max(0.0, min(wait, 0.1)))
        if self.watch.take():
            target = (
                self.clock.on_message(self.watch.utime, self.watch.wall_time)
                if self.watch.utime is not None
                else self.clock.on_silence(self._wall())
            )
        else:
            target = self.clock.on_silence(self._wall())
            if self.stamps is not None and time.monotonic() - self.stamps.real > LOCKSTEP_SILENCE_S:
                raise LcmTimeout(f"lock step: no state for {LOCKSTEP_SILENCE_S:g} s")
        if target is None:
            return False
        self._tick(target)
        return True

    def run(self, duration: float) -> LoopStats:
        """Ticks until the controller clock reaches `duration` (s), then sends damping."""
        try:
            while self.clock.t < duration - 1e-9:
                self.poll()
        except KeyboardInterrupt:  # Ctrl-C or SIGTERM (`alma run` turns it into one): end the run
            log.warning("controller interrupted at t = %.3f s", self.clock.t)
        finally:
            self.stop()
        return self.stats

    def stop(self, repeats: int = STOP_REPEATS) -> None:
        """Publishes damping commands: the controller is going away. A few, a period apart:
        LCM (as DrakeLcm subscribes) drops a message that arrives before the previous one was
        handled, and the last tick's command has only just gone out."""
        station = self.station
        model = station.model
        gains = damping_gains(model, station.config.damping_kd_leg, station.config.damping_kd_arm)
        for k in range(1, repeats + 1):
            if self._blocking:
                time.sleep(station.period)
            t = self.clock.t + k * station.period
            msg = command_message(
                model,
                int(round(t * 1e6)),
                0,
                self.clock.tick + k,
                joint_command_t.MODE_DAMPING,
                np.zeros(model.n_joints),
                kd=gains,
            )
            station.lcm.Publish(station.channels.command, msg.encode())

    # --- internals -----------------------------------------------------------------------

    def _pump(self, timeout_s: float) -> None:
        lcm = self.station.lcm
        n = lcm.HandleSubscriptions(int(math.ceil(timeout_s * 1000)) if timeout_s > 0 else 0)
        while n:  # drain: only the newest state matters
            n = lcm.HandleSubscriptions(0)

    def _force_subscriber(self) -> None:
        self.station.subscriber.ExecuteForcedEvents(self._contexts["subscriber"], False)

    def _judge(self) -> None:
        """A state message arrived (outside any simulator step): judge it now."""
        self.stats.state_messages += 1
        self._force_subscriber()
        self.station.receiver.ExecuteForcedEvents(self._contexts["receiver"], False)

    def _tick(self, target: int) -> None:
        start = time.perf_counter()
        periods = max(1, target - self.clock.tick)  # a lost state message makes it 2
        if target > 0:
            self.simulator.AdvanceTo(target * self.clock.period)
        self.simulator.AdvancePendingEvents()
        self.clock.commit(target)
        self.station.command_publisher.ForcedPublish(self._contexts["command"])
        mode = int(self.safety()[SAFETY_MODE])
        if target % STATUS_EVERY == 0 or mode != self._last_mode:
            self.station.status_publisher.ForcedPublish(self._contexts["status"])
        self._last_mode = mode
        self.stats.ticks += periods
        self.stats.commands += 1
        self.stats.fallback_ticks = self.clock.fallback_ticks
        self.stats.resyncs = self.clock.resyncs
        if mode != RUNNING:
            self.stats.damping_ticks += periods
        self.stats.tick_times_s.append(time.perf_counter() - start)
        self.stats.command_walls.append(self._wall())

    def safety(self) -> np.ndarray:
        return self._safety_port.Eval(self._station_context)

    def rejects(self) -> dict[str, int]:
        s = self.safety()
        return {k: int(c) for k, c in zip(REJECT_KINDS, s[SAFETY_REJECTS:])}

    def accepted(self) -> int:
        return int(self.safety()[SAFETY_ACCEPTED])


def run_lcm(built, simulator, duration: float) -> tuple[float, dict]:
    """`alma run --backend lcm`: waits for the robot, runs `duration` s; (wall s, metrics)."""
    loop = ControllerLoop(built, simulator)
    loop.start()
    start = time.perf_counter()
    loop.run(duration)
    wall = time.perf_counter() - start
    return wall, loop.stats.summary(loop.rejects(), loop.accepted())
