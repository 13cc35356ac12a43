"""Message codec, gate and clock of the LCM link: plain logic, exact answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from alma.station.lcm_clock import MessageClock
from alma.station.lcm_codec import (
    JointCommand,
    Rejection,
    RobotState,
    command_message,
    damping_gains,
    decode_command,
    decode_state,
    state_message,
)
from alma.station.lcm_safety import OUT_OF_SEQUENCE, REJECT_KINDS, GateBook, gate
from alma.station.lcm_serializer import Received, TaggedSerializer, message_tag
from alma.station.lcmtypes import joint_command_t, robot_state_t


@pytest.fixture(scope="module")
def model(robot):
    return robot[2]


def _state(model, seed=0):
    rng = np.random.default_rng(seed)
    x = np.concatenate([model.q_nominal, rng.normal(size=model.nv)])
    x[model.joint_q_indices] += rng.normal(scale=0.1, size=model.n_joints)
    tau = rng.normal(size=model.n_joints)
    return x, tau, np.array([1.0, 0.0, 1.0, 1.0])


def test_state_round_trips_whatever_the_order_of_the_named_arrays(model):
    x, tau, contacts = _state(model)
    msg = state_message(model, 2_500, 1, x, tau, contacts, robot_state_t.MODE_COMMANDED)
    wire = robot_state_t.decode(msg.encode())
    perm = np.random.default_rng(1).permutation(model.n_joints)
    for name in ("joint_name", "joint_position", "joint_velocity", "joint_torque"):
        setattr(wire, name, [getattr(wire, name)[i] for i in perm])
    wire.foot_name, wire.foot_contact = wire.foot_name[::-1], wire.foot_contact[::-1]
    got = decode_state(wire, model)
    assert isinstance(got, RobotState)
    np.testing.assert_array_equal(got.x, x)
    np.testing.assert_array_equal(got.joint_torques, tau)
    np.testing.assert_array_equal(got.foot_contacts, contacts)
    assert (got.utime, got.seq, got.mode) == (2_500, 1, robot_state_t.MODE_COMMANDED)


def _drop_last_joint(msg) -> None:
    for name in ("joint_name", "joint_position", "joint_velocity", "joint_torque"):
        setattr(msg, name, getattr(msg, name)[:-1])
    msg.num_joints -= 1  # consistent arrays, but the robot has 18 joints


@pytest.mark.parametrize(
    "kind, spoil",
    [
        ("wrong_size", lambda m: setattr(m, "joint_torque", m.joint_torque[:-1])),
        ("wrong_size", _drop_last_joint),
        ("unknown_name", lambda m: m.joint_name.__setitem__(3, "LF_KNEE_TYPO")),
        ("unknown_name", lambda m: m.foot_name.__setitem__(0, "XX")),
        ("duplicate_name", lambda m: m.joint_name.__setitem__(1, m.joint_name[0])),
        ("non_finite", lambda m: m.joint_velocity.__setitem__(5, math.nan)),
        ("non_finite", lambda m: m.base_position.__setitem__(2, math.inf)),
        ("bad_quaternion", lambda m: setattr(m, "base_orientation", [0.9, 0.0, 0.0, 0.0])),
        ("bad_mode", lambda m: setattr(m, "mode", 9)),
    ],
)
def test_malformed_states_are_rejected_by_kind(model, kind, spoil):
    x, tau, contacts = _state(model)
    msg = state_message(model, 0, 1, x, tau, contacts, robot_state_t.MODE_COMMANDED)
    spoil(msg)
    got = decode_state(msg, model)
    assert isinstance(got, Rejection) and got.kind == kind, got
    assert kind in REJECT_KINDS


def test_command_round_trips_and_malformed_commands_are_rejected(model):
    n = model.n_joints
    tau, kp, kd, q, v = (np.arange(n) + k for k in range(5))
    msg = command_message(
        model, 10, 5, 3, joint_command_t.MODE_TORQUE, tau, kp=kp, kd=kd, position=q, velocity=v
    )
    got = decode_command(joint_command_t.decode(msg.encode()), model)
    assert isinstance(got, JointCommand) and (got.utime, got.state_utime, got.seq) == (10, 5, 3)
    for name, want in (("torque", tau), ("kp", kp), ("kd", kd), ("position", q), ("velocity", v)):
        np.testing.assert_array_equal(getattr(got, name), want)
    msg.kd[2] = math.nan
    assert decode_command(msg, model).kind == "non_finite"
    short = command_message(model, 0, 0, 1, joint_command_t.MODE_TORQUE, tau)
    for f in ("joint_name", "torque", "position", "velocity", "kp", "kd"):
        setattr(short, f, getattr(short, f)[:12])
    short.num_joints = 12  # the legs only: the arm would go limp
    assert decode_command(short, model).kind == "wrong_size"
    msg = command_message(model, 0, 0, 1, 7, tau)
    assert decode_command(msg, model).kind == "bad_mode"


def test_damping_gains_split_legs_and_arm(model):
    kd = damping_gains(model, 5.0, 1.0)
    assert [kd[model.joint_names.index(j)] for j in model.arm_joints] == [1.0] * 6
    assert sorted(set(kd)) == [1.0, 5.0] and (kd == 5.0).sum() == 12


def test_tagged_serializer_never_throws_and_tags_by_content():
    from pydrake.common.value import AbstractValue

    serializer = TaggedSerializer(robot_state_t)
    value = serializer.CreateDefaultValue()
    assert value.get_value() == Received()
    data = robot_state_t().encode()
    serializer.Deserialize(data, value)
    first = value.get_value()
    assert isinstance(first.message, robot_state_t) and first.tag == message_tag(data)
    serializer.Deserialize(b"\x00garbage", value)
    assert value.get_value().message is None and "Error" in value.get_value().error
    serializer.Deserialize(data, value)
    assert value.get_value().tag == first.tag  # the same bytes are the same message
    assert isinstance(AbstractValue.Make(first).Clone().get_value(), Received)


def test_gate_sequence_staleness_and_recovery():
    book = GateBook()
    assert book.stale(0.0, 0.02) and book.age(0.0) == -1.0
    book, v = gate(book, 1.0, seq=10, rejection_kind=None, t=0.0, max_age=0.02)
    assert v.accepted and book.accepted == 1 and not book.stale(0.01, 0.02)
    assert gate(book, 1.0, 11, None, 0.005, 0.02)[1].new is False  # same tag: nothing new
    book, v = gate(book, 2.0, 10, None, 0.005, 0.02)  # not above the last accepted
    assert (
        v.kind == OUT_OF_SEQUENCE
        and book.sequence_fault
        and book.reject_counts()[OUT_OF_SEQUENCE] == 1
    )
    book, v = gate(book, 3.0, 12, "non_finite", 0.0075, 0.02)
    assert v.kind == "non_finite" and book.sequence_fault  # malformed messages do not clear it
    book, v = gate(book, 4.0, 13, None, 0.01, 0.02)
    assert v.accepted and not book.sequence_fault and book.t_accept == 0.01
    assert book.stale(0.0301, 0.02) and book.age(0.0301) == pytest.approx(0.0201)
    book, v = gate(book, 5.0, 1, None, 0.05, 0.02)  # stale: a restarted sender is a new stream
    assert v.accepted and book.last_seq == 1
    assert GateBook.from_vector(book.to_vector()) == book


def test_clock_follows_messages_on_the_tick_grid():
    clock = MessageClock(period=0.0025, fallback_s=0.01, resync_s=0.04)
    clock.start(utime=1_000_000, wall=100.0)
    assert clock.t == 0.0
    assert clock.on_message(1_002_500, 100.0025) == 1
    clock.commit(1)
    assert clock.on_message(1_002_600, 100.0026) is None  # between ticks: no tick
    assert clock.on_message(1_007_400, 100.0074) == 2  # floor to the grid (a message was lost)
    clock.commit(2)
    assert clock.on_message(1_007_500, 100.0075) == 3
    clock.commit(3)


def test_clock_runs_on_the_wall_when_messages_stop_and_resyncs():
    clock = MessageClock(period=0.0025, fallback_s=0.01, resync_s=0.04)
    clock.start(0, wall=0.0)
    assert clock.on_silence(0.009) is None  # not silent long enough
    assert clock.next_wall_deadline() == pytest.approx(0.01)
    tick = clock.on_silence(0.0301)
    assert tick == 12 and clock.fallback_ticks == 12
    clock.commit(tick)
    assert clock.next_wall_deadline() == pytest.approx(0.0325)
    # The robot resumes from where it stopped (e.g. it was paused): one tick ahead, re-anchored.
    assert clock.on_message(2_500, 0.031) == 13 and clock.resyncs == 1
    clock.commit(13)
    assert clock.on_message(5_000, 0.0335) == 14
    clock.commit(14)
    # A jump of a second (the robot restarted its clock): one tick, not 400.
    assert clock.on_message(1_005_000, 0.036) == 15 and clock.resyncs == 2
    with pytest.raises(ValueError):
        MessageClock(0.0, 1.0, 1.0)
