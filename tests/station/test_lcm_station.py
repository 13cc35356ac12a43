"""The LCM station in process: robot-sim and the controller in lock step on one `memq://` LCM.

The robot steps 1 ms at a time and the controller polls after each step; the controller's
"wall clock" is the robot's clock, so the runs are deterministic. A `LossyRelay` between
the two channel prefixes injects the faults.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator

from alma.diagram import build
from alma.estimation.estimation_config import TrueState
from alma.metrics.wbc import compute_wbc_metrics
from alma.run import RunOptions, run
from alma.scenario import load_scenario
from alma.station import ports
from alma.station.lcm import station as lcm_station
from alma.station.lcm.applier import COMMANDED, DAMPING, TIMEOUT_DAMPING, WAITING, CommandApplier
from alma.station.lcm.codec import command_message, damping_gains, decode_state, state_message
from alma.station.lcm.lcmtypes import controller_status_t, joint_command_t, robot_state_t
from alma.station.lcm.loop import ControllerLoop
from alma.station.lcm.receiver import (
    DAMPING_SEQUENCE,
    DAMPING_STALE,
    RUNNING,
    SAFETY_ACCEPTED,
    SAFETY_MODE,
    SAFETY_REJECTS,
    StateReceiver,
    decode_state_needing_base,
)
from alma.station.lcm.relay import LossyRelay
from alma.station.lcm.robot_sim import RobotSim
from alma.station.lcm.safety import REJECT_KINDS
from alma.station.lcm.serializer import Received, message_tag


class Lockstep:
    """robot-sim (prefix R_) ↔ relay ↔ controller (prefix C_), stepped together."""

    def __init__(self, scenario_name: str = "gripper_circle", estimation=None, **lcm_overrides):
        self.lcm = DrakeLcm("memq://")
        robot_scenario, controller_scenario = (
            load_scenario(scenario_name),
            load_scenario(scenario_name),
        )
        for s, prefix in ((robot_scenario, "R_"), (controller_scenario, "C_")):
            s.lcm.channel_prefix = prefix
            s.estimation = estimation or s.estimation
            for key, value in lcm_overrides.items():
                setattr(s.lcm, key, value)
        self.relay = LossyRelay(self.lcm, "R_", "C_")
        self.robot = RobotSim(robot_scenario, lcm=self.lcm, realtime=False)
        self.built = build(controller_scenario, backend="lcm", lcm=self.lcm)
        self.simulator = Simulator(self.built.diagram)
        self.loop = ControllerLoop(
            self.built, self.simulator, wall=self.robot.clock, blocking=False
        )
        self.statuses: list[controller_status_t] = []
        self.robot_modes: list[tuple[float, int]] = []
        self.lcm.Subscribe(
            "C_STATUS", lambda data: self.statuses.append(controller_status_t.decode(data))
        )
        self.lcm.Subscribe(
            "R_STATE",
            lambda data: self.robot_modes.append(
                (self.robot.time, robot_state_t.decode(data).mode)
            ),
        )
        # The robot publishes its waiting state; the controller starts on it and answers.
        self.robot.parts.state_publisher.ForcedPublish(self.robot._ctx["publisher"])
        self.loop.start(timeout_s=1.0)
        assert self.robot.wait_for_command(timeout_s=0.0)

    def advance(self, until: float, at_step=None) -> None:
        while self.robot.time < until - 1e-9:
            if at_step is not None:
                at_step(self.robot.time)
            self.robot.step()
            self.loop.poll()

    def metrics(self) -> dict:
        return compute_wbc_metrics(self.built, self.simulator.get_context())

    def safety(self) -> np.ndarray:
        return self.loop.safety()


@pytest.fixture(scope="module")
def model(robot):
    return robot[2]


def test_lcm_station_exports_exactly_the_sim_contract(model):
    sim = build(load_scenario("gripper_circle")).station.diagram
    station = lcm_station.make_lcm_station(
        load_scenario("gripper_circle"), DrakeLcm("memq://")
    ).diagram
    sizes = ports.PortSizes(model.nq, model.nv, model.n_joints)
    ports.check_station(station, sizes, sensors=True)  # the raw sensors too (issue 15)
    for name in ports.CONTROLLER_INPUTS:
        assert station.GetInputPort(name).size() == sim.GetInputPort(name).size()
    for name in ports.CONTROLLER_OUTPUTS + ports.SENSOR_OUTPUTS:
        assert station.GetOutputPort(name).size() == sim.GetOutputPort(name).size()
    inputs = {station.get_input_port(i).get_name() for i in range(station.num_input_ports())}
    outputs = {station.get_output_port(i).get_name() for i in range(station.num_output_ports())}
    contract = set(ports.CONTROLLER_OUTPUTS + ports.SENSOR_OUTPUTS)
    assert inputs == set(ports.CONTROLLER_INPUTS) | set(lcm_station.LCM_ONLY_INPUTS)
    assert outputs == contract | set(lcm_station.LCM_ONLY_OUTPUTS)
    assert all(
        n.startswith("lcm_") for n in (inputs | outputs) - contract - set(ports.CONTROLLER_INPUTS)
    )


def _received(msg) -> Received:
    data = msg.encode()
    return Received(message_tag(data), type(msg).decode(data))


def test_receiver_keeps_the_last_valid_state_counts_and_logs_each_kind_once(model, caplog):
    receiver = StateReceiver(model, period=0.0025, max_state_age=0.02)
    context = receiver.CreateDefaultContext()
    port = receiver.GetInputPort("lcm_message")
    x = np.concatenate([model.q_nominal, np.full(model.nv, 0.1)])
    tau = np.arange(model.n_joints, dtype=float)

    def feed(t, msg):
        """A message arrives at t: the loop has the receiver judge it (its forced update)."""
        context.SetTime(t)
        port.FixValue(
            context, AbstractValue.Make(_received(msg) if msg is not None else Received())
        )
        receiver.ExecuteForcedEvents(context, False)
        return (
            receiver.GetOutputPort("estimated_state").Eval(context).copy(),
            receiver.GetOutputPort("safety").Eval(context).copy(),
        )

    out, safety = feed(0.0, None)  # nothing yet: the nominal state, stale
    assert np.allclose(out[: model.nq], model.q_nominal) and safety[SAFETY_MODE] == DAMPING_STALE
    good = state_message(model, 0, 1, x, tau, np.ones(4), robot_state_t.MODE_COMMANDED)
    out, safety = feed(0.0025, good)
    assert (
        np.array_equal(out, x) and safety[SAFETY_MODE] == RUNNING and safety[SAFETY_ACCEPTED] == 1
    )
    caplog.set_level(logging.WARNING, logger="alma.lcm")
    for seq in (2, 3):
        bad = state_message(
            model, seq, seq, x * 0 + np.nan, tau, np.ones(4), robot_state_t.MODE_COMMANDED
        )
        out, safety = feed(0.0025 * (seq + 1), bad)
        assert np.array_equal(out, x)  # the last valid state, never NaN
    assert safety[SAFETY_REJECTS + REJECT_KINDS.index("non_finite")] == 2
    assert sum("non_finite" in r.getMessage() for r in caplog.records) == 1
    out, safety = feed(0.03, None)  # 27.5 ms since the last valid state
    assert safety[SAFETY_MODE] == DAMPING_STALE
    x2 = x.copy()
    x2[7] += 0.1
    out, safety = feed(
        0.0325, state_message(model, 4, 4, x2, tau, np.ones(4), robot_state_t.MODE_COMMANDED)
    )
    assert np.array_equal(out, x2) and safety[SAFETY_MODE] == RUNNING


def test_command_applier_law_timeout_and_recovery(model):
    kd_damp = damping_gains(model, 5.0, 1.0)
    applier = CommandApplier(model, period=0.001, command_timeout=0.02, damping_kd=kd_damp)
    simulator = Simulator(applier)
    context = simulator.get_mutable_context()
    x = np.concatenate([model.q_nominal, np.zeros(model.nv)])
    qd = np.linspace(-1, 1, model.n_joints)
    x[model.nq + model.joint_v_indices] = qd
    applier.GetInputPort("estimated_state").FixValue(context, x)
    port = applier.GetInputPort("lcm_message")

    def at(t, msg=None):
        """The plant step at t (its periodic update) with `msg` the newest command."""
        if msg is not None:
            port.FixValue(context, AbstractValue.Make(_received(msg)))
        simulator.AdvanceTo(t)
        simulator.AdvancePendingEvents()
        return applier.GetOutputPort("actuation").Eval(context).copy(), applier.GetOutputPort(
            "mode"
        ).Eval(context)[0]

    port.FixValue(context, AbstractValue.Make(Received()))
    simulator.Initialize()
    tau, mode = at(0.0)
    assert mode == WAITING and not tau.any()
    n = model.n_joints
    q_target = model.nominal_joint_positions + 0.01
    cmd = command_message(
        model,
        0,
        0,
        1,
        joint_command_t.MODE_TORQUE,
        np.full(n, 1.0),
        kp=np.full(n, 100.0),
        kd=np.full(n, 2.0),
        position=q_target,
    )
    tau, mode = at(0.001, cmd)
    want = np.clip(1.0 + 100.0 * 0.01 - 2.0 * qd, -model.effort_limit, model.effort_limit)
    assert mode == COMMANDED and np.allclose(tau, want)
    huge = command_message(model, 1, 0, 2, joint_command_t.MODE_TORQUE, np.full(n, 1e6))
    tau, mode = at(0.002, huge)
    assert np.allclose(tau, model.effort_limit)  # clamped
    tau, mode = at(0.0225)  # 20.5 ms without a command
    assert mode == TIMEOUT_DAMPING and np.allclose(tau, -kd_damp * qd)
    damp = command_message(model, 2, 0, 1, joint_command_t.MODE_DAMPING, np.zeros(n), kd=kd_damp)
    tau, mode = at(0.023, damp)  # a restarted controller (seq 1) is accepted after the timeout
    assert mode == DAMPING and np.allclose(tau, -kd_damp * qd)


@pytest.fixture(scope="module")
def clean_lockstep():
    rig = Lockstep()
    rig.advance(1.5)
    return rig


def test_lockstep_tracks_like_the_direct_simulation(clean_lockstep):
    """The robot sends its raw sensors (no base estimate); the controller side runs the state
    estimator on them (`estimation: !Filter`, the default) and tracks as the direct run does."""
    direct = run(load_scenario("gripper_circle"), RunOptions(duration=1.5)).metrics
    lcm = clean_lockstep.metrics()
    assert lcm["gripper_rms_error_m"] < 1.5 * direct["gripper_rms_error_m"], (lcm, direct)
    assert clean_lockstep.built.estimator_logs  # the estimator on the controller side
    log = clean_lockstep.built.estimator_logs["imu"].FindLog(clean_lockstep.simulator.get_context())
    f = np.linalg.norm(log.data()[:3, 10:], axis=0)  # the robot's IMU (upside down), standing
    assert np.abs(f - 9.81).max() < 0.5
    stats = clean_lockstep.loop.stats
    assert stats.damping_ticks == 0 and stats.fallback_ticks == 0 and stats.resyncs == 0
    assert (
        stats.ticks == 602
    )  # one per state message: the waiting robot's, then physics t = 0, 2.5 ms, ..., 1.5 s
    assert clean_lockstep.robot.summary(0.0)["fraction_commanded"] == 1.0
    assert {s.mode for s in clean_lockstep.statuses} == {controller_status_t.MODE_RUNNING}
    assert (
        clean_lockstep.statuses[-1].solve_status == 0
        and "gripper_motion" in clean_lockstep.statuses[-1].task_name
    )


def test_faults_switch_both_sides_to_damping_and_both_recover(caplog):
    caplog.set_level(logging.WARNING)
    rig = Lockstep()
    model = rig.robot.model
    relay = rig.relay
    modes_seen = []

    def faults(t):
        relay.hold["state"] = 0.30 <= t < 0.34  # 40 ms without state: the controller damps
        relay.hold["command"] = 0.60 <= t < 0.64  # 40 ms without commands: the robot damps
        if abs(t - 0.45) < 1e-9:  # malformed states on the controller's channel
            x = rig.robot.state()
            nan = state_message(model, 1, 10**9, x * np.nan, np.zeros(18), np.ones(4), 1)
            relay.inject("state", nan.encode())
            relay.inject("state", b"not an lcm message")
            typo = state_message(model, 2, 10**9 + 1, x, np.zeros(18), np.ones(4), 1)
            typo.joint_name[0] = "LF_HAA_typo"
            relay.inject("state", typo.encode())
        if abs(t - 0.50) < 1e-9:  # an old state (out of sequence)
            old = state_message(model, 1, 1, rig.robot.state(), np.zeros(18), np.ones(4), 1)
            relay.inject("state", old.encode())

    def record(t):
        faults(t)
        modes_seen.append((t, int(rig.safety()[SAFETY_MODE])))

    rig.advance(0.9, at_step=record)
    controller_modes = [m for _, m in modes_seen]
    assert DAMPING_STALE in controller_modes and DAMPING_SEQUENCE in controller_modes
    stale_from = next(t for t, m in modes_seen if m == DAMPING_STALE)
    assert 0.315 <= stale_from <= 0.325  # max_state_age (20 ms) after the last state (t ≈ 0.3)
    assert all(m == RUNNING for t, m in modes_seen if t > 0.52)  # recovered
    robot_modes = [m for _, m in rig.robot_modes]
    assert (
        DAMPING in robot_modes and TIMEOUT_DAMPING in robot_modes and robot_modes[-1] == COMMANDED
    )
    timeout_from = next(t for t, m in rig.robot_modes if m == TIMEOUT_DAMPING)
    assert (
        0.615 <= timeout_from <= 0.625
    )  # command_timeout (20 ms) after the last command (t ≈ 0.6)
    rejects = dict(zip(REJECT_KINDS, rig.safety()[SAFETY_REJECTS:]))
    assert (
        rejects["non_finite"] >= 1 and rejects["undecodable"] >= 1 and rejects["unknown_name"] >= 1
    )
    assert rejects["out_of_sequence"] >= 1
    for kind in ("non_finite", "undecodable", "unknown_name", "out_of_sequence"):
        assert sum(f"({kind})" in r.getMessage() for r in caplog.records) == 1
    statuses = {s.mode for s in rig.statuses}
    assert {
        controller_status_t.MODE_DAMPING_STALE,
        controller_status_t.MODE_DAMPING_SEQUENCE,
    } <= statuses
    x = rig.robot.state()
    assert x[6] > 0.9 * model.nominal_base_height  # still standing after the faults
    assert not math.isnan(rig.metrics()["gripper_rms_error_m"])


def test_a_controller_without_status_ports_runs_on_the_lcm_station_too():
    rig = Lockstep("stand")  # JointPd: no `status` or `task_errors` outputs to forward
    rig.advance(0.3)
    assert rig.loop.stats.damping_ticks == 0 and rig.robot.mode() == COMMANDED
    last = rig.statuses[-1]
    assert last.solve_status == -1 and last.num_tasks == 0 and last.messages_accepted > 100
    rig.loop.stop()  # the controller leaves: it says so with a damping command
    for _ in range(5):
        rig.robot.step()
    assert rig.robot.mode() == DAMPING


def test_a_robot_with_its_own_estimator_sends_its_base_pose_and_twist(model):
    """`lcm.robot_base_estimate`: the robot sends its base pose and twist with the raw sensors
    and `estimation: !TrueState` reads them; a message without them is rejected by name when
    the controller needs them, and read for its raw sensors when it estimates (`!Filter`)."""
    x = np.concatenate([model.q_nominal, np.zeros(model.nv)])
    x[4] = 0.3
    imu = np.array([0.0, 0.0, 9.81, 0.0, 0.0, 0.01])
    args = (model, 1, 1, x, np.zeros(model.n_joints), np.ones(4), robot_state_t.MODE_COMMANDED)
    raw = state_message(*args, imu=imu, base_estimate=False)
    assert not raw.has_base_estimate and list(raw.imu_angular_rate) == [0.0, 0.0, 0.01]
    decoded = decode_state(raw, model)
    assert np.array_equal(decoded.imu, imu) and not decoded.has_base_estimate
    assert decoded.x[4] == 0.0 and np.array_equal(decoded.x[7 : model.nq], x[7 : model.nq])
    assert decode_state_needing_base(raw, model).kind == "no_base_estimate"
    assert decode_state_needing_base(state_message(*args, imu=imu), model).x[4] == 0.3
    rig = Lockstep(estimation=TrueState(), robot_base_estimate=True)
    rig.advance(0.5)
    assert rig.robot.parts.encoder._base_estimate and not rig.built.estimator_logs
    stats = rig.loop.stats
    assert stats.damping_ticks == 0 and stats.fallback_ticks == 0 and stats.ticks > 200


def test_no_lcm_system_keeps_state_outside_its_context():
    """Both ends' systems (the gated receivers' judgement is a cache entry of the Context, their
    log-once record the book's counts): no LeafSystem attribute changes while they run."""
    from tests.test_two_contexts import mutated_attributes

    rig = Lockstep()
    changed = mutated_attributes(rig.built.diagram, lambda: rig.advance(0.05))
    changed += mutated_attributes(rig.robot.parts.diagram, lambda: rig.advance(0.1))
    assert changed == []
