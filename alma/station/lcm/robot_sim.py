"""`alma robot-sim SCENARIO`: the simulated robot as a process that speaks only LCM.

It is what a real robot's bridge would be: the scenario's sim station (plant, ground, scene
objects, pushes) whose actuation comes from the command channel and whose state goes out on
the state channel at `lcm.state_rate_hz` (400 Hz), in real time.

    command channel ─► LcmSubscriberSystem ─► CommandApplier ─► station ─► StateEncoder ─►
                                                                   LcmPublisherSystem ─► state channel

Timeline: until the first valid command arrives the physics is paused and the initial state
is published at the state rate (mode WAITING), so a controller can start at any time and
capture the robot standing as in simulation; then the physics starts at t = 0 (the state's
clock goes on from the waiting time). Each 1 ms plant step is computed when the wall clock
reaches its end, with the newest command — a command received during a step acts on that
step. After `command_timeout_s` without a valid command the joints are damped, and they
recover when commands resume (`lcm_applier.CommandApplier`).

The summary's loop latency is "state sent → its command back on the robot" in wall-clock
time: each state's send time is noted as it is serialized for publishing (`SendTimes`), and a
command's latency is the time the robot takes it minus the send time of the state it names
(`state_utime`). The robot takes commands between plant steps (see `_wait_until`), so this
includes the wait for the next step, when the command can act. (The robot's clock would not
do: it moves in 1 ms plant steps, and a state stamped at a 2.5 ms tick between two steps goes
out at the end of the step.)

`realtime_rate` < 1 slows the robot down on a machine too slow for real time (the controller
follows the robot's clock, so the loop stays consistent); `wall` and `realtime` are
injectable so that tests can step the robot in lock step with a controller on one `memq://` LCM.
With `lcm.lockstep` (`--lockstep`, two processes in simulated time) the physics waits, before
each step, for the command answering the newest state sent (at most `LOCKSTEP_WAIT_S` of real
time, else it goes on and counts a `lockstep_timeouts`); the waiting phase stays in real time.
"""

from __future__ import annotations

import gc
import logging
import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, TriggerType
from pydrake.systems.lcm import (
    LcmInterfaceSystem,
    LcmPublisherSystem,
    LcmSubscriberSystem,
)

from alma.station import ports
from alma.station.lcm.applier import (
    COMMANDED,
    DAMPING,
    MODE_NAMES,
    TIMEOUT_DAMPING,
    WAITING,
    CommandApplier,
)
from alma.station.lcm.codec import JointCommand, damping_gains, decode_command
from alma.station.lcm.config import Channels
from alma.station.lcm.lcmtypes import joint_command_t
from alma.station.lcm.safety import GateBook
from alma.station.lcm.serializer import TaggedSerializer
from alma.station.lcm.state_encoder import StateEncoder
from alma.station.lcm.watch import CommandWatch, SendTimes
from alma.station.sim.disturbances import PushGenerator
from alma.station.sim.station import make_sim_station

if TYPE_CHECKING:  # the type alone: the station never imports the schema (issue 13)
    from alma.scenario import Scenario

log = logging.getLogger("alma.station.lcm.robot_sim")

MAX_LAG_S = 0.01  # behind real time by more than this: do not catch up in a burst
LOCKSTEP_WAIT_S = 30.0  # lock step: real seconds a step waits for its command at most
LOCKSTEP_RESEND_S = 1.0  # lock step: real seconds without the command, then the state again


@dataclass
class RobotSimParts:
    diagram: object
    station: object  # the SimStation inside
    subscriber: object
    applier: CommandApplier
    encoder: StateEncoder
    state_publisher: object
    channels: Channels
    send_times: SendTimes


def make_robot_sim_diagram(
    scenario: Scenario, lcm, meshcat=None, wall=time.monotonic
) -> RobotSimParts:
    """The robot-side diagram: the scenario's sim station behind the LCM channels (`wall`
    stamps the states' send times)."""
    config = scenario.lcm
    channels = Channels.from_config(config)
    builder = DiagramBuilder()
    station = make_sim_station(scenario, meshcat=meshcat)
    builder.AddNamedSystem("station", station.diagram)
    model = station.model
    interface = builder.AddNamedSystem("lcm", LcmInterfaceSystem(lcm))
    subscriber = builder.AddNamedSystem(
        "command_subscriber",
        LcmSubscriberSystem(channels.command, TaggedSerializer(joint_command_t), interface),
    )
    kd = damping_gains(model, config.damping_kd_leg, config.damping_kd_arm)
    applier = builder.AddSystem(
        CommandApplier(
            model, scenario.plant.time_step, config.command_timeout_s, kd, channels.command
        )
    )
    builder.Connect(subscriber.get_output_port(), applier.GetInputPort("lcm_message"))
    builder.Connect(
        station.diagram.GetOutputPort(ports.ESTIMATED_STATE),
        applier.GetInputPort("estimated_state"),
    )
    builder.Connect(
        applier.GetOutputPort("actuation"), station.diagram.GetInputPort(ports.ACTUATION)
    )
    builder.Connect(  # the gripper opens (its grasp releases) as the command says
        applier.GetOutputPort("gripper_command"),
        station.diagram.GetInputPort(ports.GRIPPER_COMMAND),
    )

    encoder = builder.AddSystem(
        StateEncoder(
            model, station.plant, station.robot, config.state_rate_hz, config.robot_base_estimate
        )
    )
    for name in (ports.ESTIMATED_STATE, ports.MEASURED_JOINT_TORQUES) + ports.SENSOR_OUTPUTS:
        if station.diagram.HasOutputPort(name):  # (the IMU and encoders: with `!Filter`)
            builder.Connect(station.diagram.GetOutputPort(name), encoder.GetInputPort(name))
    builder.Connect(
        station.diagram.GetOutputPort(ports.SIM_CONTACT_RESULTS),
        encoder.GetInputPort("contact_results"),
    )
    builder.Connect(applier.GetOutputPort("mode"), encoder.GetInputPort("mode"))
    send_times = SendTimes(wall)
    state_publisher = builder.AddNamedSystem(
        "state_publisher",
        LcmPublisherSystem(
            channels.state,
            send_times,
            interface,
            publish_triggers={TriggerType.kForced, TriggerType.kPeriodic},
            publish_period=1.0 / config.state_rate_hz,
        ),
    )
    builder.Connect(encoder.GetOutputPort("state"), state_publisher.get_input_port())
    if scenario.pushes:
        pusher = builder.AddSystem(PushGenerator(station.plant, scenario.pushes))
        builder.Connect(
            pusher.GetOutputPort("spatial_forces"),
            station.diagram.GetInputPort(ports.SIM_APPLIED_SPATIAL_FORCE),
        )
    diagram = builder.Build()
    diagram.set_name(f"robot_sim_{scenario.name}" if scenario.name else "robot_sim")
    return RobotSimParts(
        diagram, station, subscriber, applier, encoder, state_publisher, channels, send_times
    )


class RobotSim:
    def __init__(
        self,
        scenario: Scenario,
        lcm=None,
        meshcat=None,
        wall=time.monotonic,
        realtime: bool = True,
        realtime_rate: float = 1.0,
    ):
        if not realtime_rate > 0:
            raise ValueError(f"realtime_rate must be > 0, got {realtime_rate}")
        if lcm is None:
            lcm = DrakeLcm(scenario.lcm.url)
        self.scenario = scenario
        self.lcm = lcm
        self.parts = make_robot_sim_diagram(scenario, lcm, meshcat, wall)
        self.model = self.parts.station.model
        self.simulator = Simulator(self.parts.diagram)
        self.simulator.set_target_realtime_rate(0.0)  # paced by `step`
        self._root = self.simulator.get_mutable_context()
        self._wall = wall
        self._realtime = realtime
        self._slowdown = 1.0 / realtime_rate  # wall seconds per robot second
        self._h = scenario.plant.time_step
        self._rate = scenario.lcm.state_rate_hz
        self._ctx = {
            name: s.GetMyMutableContextFromRoot(self._root)
            for name, s in (
                ("subscriber", self.parts.subscriber),
                ("encoder", self.parts.encoder),
                ("publisher", self.parts.state_publisher),
                ("applier", self.parts.applier),
            )
        }
        self.commands = CommandWatch(lcm, self.parts.channels.command, self.parts.send_times, wall)
        self.started = False
        self._wall_start = 0.0
        self.mode_steps = {name: 0 for name in MODE_NAMES}
        self.timeouts = 0
        self.overruns = 0
        self.lockstep_timeouts = 0
        self.lockstep_resends = 0
        self._last_mode = WAITING
        self._waited_s = 0.0

    # --- clock and state -------------------------------------------------------------------

    @property
    def time(self) -> float:
        """Physics time (s since the physics started)."""
        return self._root.get_time()

    def clock(self) -> float:
        """The robot's clock (s), as stamped on its state messages."""
        return self.parts.encoder.clock(self._ctx["encoder"])

    def mode(self) -> int:
        return int(self.parts.applier.GetOutputPort("mode").Eval(self._ctx["applier"])[0])

    def book(self) -> GateBook:
        return GateBook.from_vector(
            self.parts.applier.GetOutputPort("book").Eval(self._ctx["applier"])
        )

    def state(self) -> np.ndarray:
        station = self.parts.station
        return station.diagram.GetOutputPort(ports.ESTIMATED_STATE).Eval(
            station.diagram.GetMyContextFromRoot(self._root)
        )

    # --- phases ------------------------------------------------------------------------------

    def wait_for_command(self, timeout_s: float = math.inf) -> bool:
        """Publishes the initial state at the state rate (physics paused) until a valid command
        arrives; returns False on timeout. Then the physics starts at t = 0."""
        period = 1.0 / self._rate
        start = self._wall()
        self._root.SetTime(0.0)
        self.simulator.Initialize()  # now, so that starting the physics takes no time
        k = 0
        while True:
            self.parts.encoder.set_clock_offset(self._ctx["encoder"], k * period)
            if k > 0:  # (Initialize published the first one)
                self.parts.state_publisher.ForcedPublish(self._ctx["publisher"])
            due = start + (k + 1) * period * self._slowdown
            while True:
                self._pump(max(0.0, due - self._wall()) if self._realtime else 0.0)
                if self.commands.take() and self._valid_command(self.commands.data):
                    self._begin((k + 1) * period)
                    return True
                if not self._realtime or self._wall() >= due:
                    break
            if self._wall() - start > timeout_s:
                return False
            k += 1

    def _valid_command(self, data: bytes | None) -> bool:
        try:
            return isinstance(
                decode_command(joint_command_t.decode(data), self.model), JointCommand
            )
        except Exception:  # noqa: BLE001 - undecodable: keep waiting
            return False

    def _begin(self, clock_offset: float) -> None:
        """The physics starts at t = 0 with the command just received; the state at t = 0 goes
        out at once (the controller is waiting for it)."""
        self._waited_s = clock_offset
        self.parts.encoder.set_clock_offset(self._ctx["encoder"], clock_offset)
        self.parts.subscriber.ExecuteForcedEvents(self._ctx["subscriber"], False)
        self.parts.state_publisher.ForcedPublish(self._ctx["publisher"])
        self.started = True
        self._wall_start = self._wall()
        log.info("robot-sim: first command after %.2f s; physics running", clock_offset)

    def step(self) -> None:
        """One plant step, computed when the wall clock reaches its end (if real time)."""
        if not self.started:
            raise RuntimeError("RobotSim.step before the first command (call wait_for_command)")
        t_next = (math.floor(self.time / self._h + 1e-6) + 1) * self._h
        if self._realtime and not self.scenario.lcm.lockstep:
            due = self._wall_start + t_next * self._slowdown
            lag = self._wall() - due
            if lag > MAX_LAG_S:  # fell behind: run slower than real time rather than burst
                self.overruns += 1
                self._wall_start += lag
                due += lag
            self._wait_until(due)
        if self.scenario.lcm.lockstep:
            self._await_answer()
        self._pump(0.0)
        self.simulator.AdvanceTo(t_next)
        mode = self.mode()
        self.mode_steps[mode] += 1
        if mode == TIMEOUT_DAMPING and self._last_mode != TIMEOUT_DAMPING:
            self.timeouts += 1
        self._last_mode = mode

    def run(self, duration: float = math.inf, wait_timeout_s: float = math.inf) -> dict:
        """Waits for the controller, then runs `duration` s of physics (or until interrupted)."""
        gc.collect()
        gc.freeze()  # long-lived objects: keep collector pauses short once the controller is there
        wall0 = self._wall()
        try:
            if not self.started and not self.wait_for_command(wait_timeout_s):
                log.warning(
                    "robot-sim: no valid command on %s within %g s",
                    self.parts.channels.command,
                    wait_timeout_s,
                )
                return self.summary(self._wall() - wall0)
            while self.time < duration - 1e-9:
                self.step()
        except KeyboardInterrupt:
            log.info("robot-sim: interrupted at t = %.3f s", self.time)
        return self.summary(self._wall() - wall0)

    def summary(self, wall_s: float) -> dict:
        book = self.book()
        lat = np.asarray(self.commands.latencies_s) if self.commands.latencies_s else np.zeros(1)
        x = self.state()
        steps = max(1, sum(self.mode_steps.values()))
        return {
            "physics_time_s": self.time if self.started else 0.0,
            "waited_s": self._waited_s,
            "wall_time_s": wall_s,
            "commands_received": self.commands.count,
            "commands_accepted": book.accepted,
            **{f"commands_rejected_{k}": v for k, v in book.reject_counts().items()},
            "command_timeouts": self.timeouts,
            "overruns": self.overruns,
            "lockstep_timeouts": self.lockstep_timeouts,
            "lockstep_resends": self.lockstep_resends,
            "fraction_commanded": self.mode_steps[COMMANDED] / steps,
            "fraction_damping": (self.mode_steps[DAMPING] + self.mode_steps[TIMEOUT_DAMPING])
            / steps,
            "loop_latency_samples": len(self.commands.latencies_s),
            "loop_latency_median_ms": float(np.median(lat) * 1e3),
            "loop_latency_p99_ms": float(np.percentile(lat, 99) * 1e3),
            "base_height_final_m": float(x[6]),
        }

    def _await_answer(self) -> None:
        """Lock step: handles LCM until a command names the newest state sent. A state can be
        lost (DrakeLcm keeps one unhandled message per channel, and the waiting phase's states
        pile up while the controller starts): after `LOCKSTEP_RESEND_S` the state is sent again
        (now: a state stamped at this step's end), counted in `lockstep_resends`."""
        start = last = time.monotonic()
        while self.commands.answered < self.parts.send_times.newest:
            now = time.monotonic()
            if now - start > LOCKSTEP_WAIT_S:
                self.lockstep_timeouts += 1
                log.warning(
                    "robot-sim: lock step: no command for state %d within %g s (newest named: %d)",
                    self.parts.send_times.newest,
                    LOCKSTEP_WAIT_S,
                    self.commands.answered,
                )
                return
            if now - last > LOCKSTEP_RESEND_S:
                self.parts.state_publisher.ForcedPublish(self._ctx["publisher"])
                self.lockstep_resends += 1
                last = now
            self._pump(0.1)

    def _wait_until(self, due: float) -> None:
        """Waits for the wall clock to reach `due`, handling LCM meanwhile: DrakeLcm queues at
        most one unhandled message per subscription (a newer one is dropped), so the robot
        blocks on the socket — for whole milliseconds (HandleSubscriptions' unit); it sleeps
        the remainder, which after a step's computation is all of the wait, and takes what
        arrived meanwhile just before the next step."""
        while True:
            remaining = due - self._wall()
            if remaining <= 0:
                return
            if remaining >= 0.001:
                self._pump(math.floor(remaining * 1000) * 1e-3)
            else:
                time.sleep(remaining)

    def _pump(self, timeout_s: float) -> None:
        n = self.lcm.HandleSubscriptions(int(math.ceil(timeout_s * 1000)) if timeout_s > 0 else 0)
        while n:
            n = self.lcm.HandleSubscriptions(0)
        if self.started and self.commands.take():
            self.parts.subscriber.ExecuteForcedEvents(self._ctx["subscriber"], False)
