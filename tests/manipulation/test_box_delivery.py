"""Picking up and putting down the box: the `BoxDeliveryCore` phases and their gripper commands
on a gripper that tracks its reference; the sim's grasp released by the gripper command; the
human lifting together; the gripper field of the LCM command; the walker's enable."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from alma.manipulation.box_delivery import (
    APPROACH,
    BOX_STATE,
    CARRY,
    CLOSING,
    DONE,
    GAVE_UP,
    LIFT,
    PLACE,
    RELEASE,
    RETREAT,
    BoxDeliveryCore,
)
from alma.manipulation.config import BoxDeliveryConfig, ForceWalkingConfig
from alma.manipulation.force_walking import ForceWalkingCore
from alma.manipulation.pose_integration import FRAME_B, FRAME_I, box_plus
from alma.station.ports import GRIPPER_CLOSED, GRIPPER_OPEN
from alma.station.sim.grasp import GraspEvents, GraspMonitor, GraspSpec
from alma.station.sim.human import HumanPull, lift_support, smoothstep

X_WH = RigidTransform(RotationMatrix.MakeZRotation(0.2), [0.9, 0.0, 0.5])
PLACE_AT = [1.0, 0.2, 0.5]


def run_core(cfg, walking, t_end, X0=None):
    """Steps the core on a gripper that follows its reference exactly; returns the phase and
    command at each tick and the final reference."""
    core = BoxDeliveryCore(cfg, X_WH)
    x = core.initial()
    X = X0 or RigidTransform([0.94, 0.0, 0.91])
    out = []
    for k in range(int(t_end / core.dt)):
        t = k * core.dt
        x, cmd = core.step(x, t, X, X, walking(t))
        if cmd.frame == FRAME_I:  # (in B with a still base the world reference is the same)
            X = box_plus(X, cmd.twist, core.dt)
        out.append((t, int(x[BOX_STATE.index("phase")]), cmd))
    return out, X


def first(out, phase):
    return next(t for t, p, _ in out if p == phase)


def test_phases_and_gripper_commands_pick_up_carry_and_put_down():
    cfg = BoxDeliveryConfig(place_position=PLACE_AT, approach_timeout=0.0)
    out, X = run_core(cfg, lambda t: 12.0 <= t < 14.0, 30.0)
    order = [APPROACH, CLOSING, LIFT, CARRY, PLACE, RELEASE, RETREAT, DONE]
    times = [first(out, p) for p in order]
    assert times == sorted(times)
    for _t, p, cmd in out:
        closed = p in (CLOSING, LIFT, CARRY, PLACE)
        assert cmd.gripper == (GRIPPER_CLOSED if closed else GRIPPER_OPEN)
        assert cmd.walk == (p == CARRY) and cmd.frame == (FRAME_B if p == CARRY else FRAME_I)
    # lifted by lift_height after the grasp dwell, carried until the walker stood place_delay s
    lift = [c for t, p, c in out if p == LIFT]
    assert sum(c.twist[5] for c in lift) * (1 / cfg.rate_hz) == pytest.approx(0.25, abs=0.02)
    assert first(out, PLACE) == pytest.approx(14.0 + cfg.place_delay, abs=0.01)
    # put down at the place position, then backed off along −x_G and up
    p_release = next(c for t, p, c in out if p == RELEASE)
    assert p_release is not None
    back = -X.rotation().matrix()[:, 0] * cfg.retreat_distance + [0, 0, cfg.retreat_height]
    np.testing.assert_allclose(X.translation(), np.array(PLACE_AT) + back, atol=0.01)


def test_the_grasp_is_where_the_box_is_told_to_be_and_a_missed_one_gives_up():
    cfg = BoxDeliveryConfig(place_position=PLACE_AT)
    out, X = run_core(cfg, lambda t: False, 6.0)
    t_lift = first(out, LIFT)
    assert t_lift < 6.0
    np.testing.assert_allclose(X.translation()[:2], X_WH.translation()[:2], atol=1e-3)
    cfg = BoxDeliveryConfig(place_position=PLACE_AT, approach_timeout=2.0, approach_speed=0.01)
    out, _ = run_core(cfg, lambda t: False, 3.0)
    assert out[-1][1] == GAVE_UP and out[-1][2].gripper == GRIPPER_OPEN
    assert not any(p == LIFT for _, p, _ in out)


def test_the_core_rejects_bad_settings():
    with pytest.raises(ValueError, match="place_position"):
        BoxDeliveryCore(BoxDeliveryConfig(place_position=[1.0]), X_WH)
    with pytest.raises(ValueError, match="lift_duration"):
        BoxDeliveryCore(BoxDeliveryConfig(place_position=PLACE_AT, lift_duration=0.0), X_WH)


class _Plant:
    def __init__(self):
        self.active = True

    def gravity_field(self):
        return type("G", (), {"gravity_vector": lambda self: np.array([0, 0, -9.81])})()

    def GetMyContextFromRoot(self, root):
        return None

    def GetMyMutableContextFromRoot(self, root):
        return None

    def GetConstraintActiveStatus(self, ctx, cid):
        return self.active

    def SetConstraintActiveStatus(self, ctx, cid, active):
        self.active = active


class _Command:
    def __init__(self):
        self.open = False

    def is_open(self, root):
        return self.open


class _Root:
    def __init__(self):
        self.t = 0.0

    def get_time(self):
        return self.t


def test_the_gripper_command_releases_the_weld_and_is_not_a_drop():
    plant, command, root = _Plant(), _Command(), _Root()
    spec = GraspSpec("box", 0, None, None, None, None)  # welded from the start
    m = GraspMonitor(plant, [spec], command=command)
    m._simulator = type("S", (), {"get_mutable_context": lambda self: None})()
    m(root)
    ev = m.events["box"]
    assert ev.engaged_at == 0.0 and plant.active
    root.t, command.open = 1.0, True
    m(root)
    assert not plant.active and ev.opened_at == 1.0 and ev.released_at is None
    root.t = 1.5
    m(root)  # stays open: nothing engages
    assert not plant.active and [e[1] for e in ev.log] == ["opened"]
    assert isinstance(ev, GraspEvents)


def test_the_human_lifts_its_share_with_an_arm_stiffness():
    assert smoothstep(-1.0) == 0.0 and smoothstep(0.5) == 0.5 and smoothstep(2.0) == 1.0
    c = HumanPull(lift_height=0.25, support_stiffness=300.0, support_damping=30.0, max_support=80)
    assert lift_support(c, 0.75, 0.75, 0.0, 16.0) == pytest.approx(16.0)
    assert lift_support(c, 0.75, 0.70, 0.1, 16.0) == pytest.approx(16.0 + 15.0 - 3.0)
    assert lift_support(c, 1.75, 0.70, 0.0, 16.0) == 80.0  # clipped
    # the spring alone does not hold a 3.3 kg end up (16 N) within 5 cm
    assert lift_support(c, 0.75, 0.70, 0.0, 0.0) < 0.5 * 3.3 * 9.81
    assert HumanPull(lift_height=0.1, share=1.5).problems()[0][0] == "lift_height"


def test_the_lcm_command_carries_the_gripper(robot):
    from alma.station.lcm.codec import JointCommand, command_message, decode_command
    from alma.station.lcm.lcmtypes import joint_command_t

    _, _, model = robot
    tau = np.zeros(model.n_joints)
    for g in (joint_command_t.GRIPPER_CLOSED, joint_command_t.GRIPPER_OPEN):
        msg = command_message(model, 1, 0, 1, joint_command_t.MODE_TORQUE, tau, gripper=g)
        got = decode_command(joint_command_t.decode(msg.encode()), model)
        assert isinstance(got, JointCommand) and got.gripper == g
    msg.gripper = 5
    assert decode_command(msg, model).kind == "bad_mode"


def test_the_walker_does_not_walk_while_disabled():
    core = ForceWalkingCore(ForceWalkingConfig(enable_after=0.0))
    s = core.initial()
    for k in range(100):
        s = core.step(s, k * core.dt, [30.0, 0.0, 0.0], 0.0, enabled=False)
    assert not s.walking and not np.any(s.command)
    s = core.step(s, 1.0, [30.0, 0.0, 0.0], 0.0, enabled=True)
    assert s.walking
