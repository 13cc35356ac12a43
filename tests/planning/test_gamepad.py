"""Gamepad teleoperation: the stick mapping, and the LeafSystem against a stand-in Meshcat."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydrake.systems.analysis import Simulator

from alma.planning.gamepad import GamepadCommand, GamepadLimits, gamepad_to_command


def test_stick_mapping_and_deadband():
    lim = GamepadLimits(vx=0.5, vy=0.3, yaw_rate=0.6, deadband=0.1)
    assert np.allclose(gamepad_to_command([0.05, -0.05, 0.0, 0.0], lim), 0.0)
    assert np.allclose(
        gamepad_to_command([0.0, -1.0, 0.0, 0.0], lim), [0.5, 0.0, 0.0]
    )  # left stick up: forward
    assert np.allclose(
        gamepad_to_command([-1.0, 0.0, 1.0, 0.0], lim), [0.0, 0.3, -0.6]
    )  # left: +vy, right: turn right
    assert gamepad_to_command([0.0, -0.55, 0, 0], lim)[0] == pytest.approx(
        0.25
    )  # halfway past the deadband


@given(st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=6))
def test_any_axes_give_a_bounded_finite_command(axes):
    cmd = gamepad_to_command(axes)
    lim = GamepadLimits()
    assert np.all(np.isfinite(cmd))
    assert abs(cmd[0]) <= lim.vx and abs(cmd[1]) <= lim.vy and abs(cmd[2]) <= lim.yaw_rate


class FakeMeshcat:
    def __init__(self):
        self.pad = SimpleNamespace(index=None, axes=[], button_values=[])

    def GetGamepad(self):
        return self.pad


def test_gamepad_system_commands_and_toggles_the_gait():
    meshcat = FakeMeshcat()
    system = GamepadCommand(meshcat, toggle=(0, 2), rate_hz=20.0)
    ctx = system.CreateDefaultContext()
    sim = Simulator(system, ctx)
    sim.AdvanceTo(0.06)
    assert np.allclose(system.GetOutputPort("base_velocity_command").Eval(ctx), 0)
    assert system.GetOutputPort("gait_command").Eval(ctx)[0] == 2
    meshcat.pad = SimpleNamespace(index=0, axes=[0.0, -1.0, 0.0, 0.0], button_values=[1.0])
    sim.AdvanceTo(0.11)
    assert system.GetOutputPort("base_velocity_command").Eval(ctx)[0] == pytest.approx(0.5)
    assert system.GetOutputPort("gait_command").Eval(ctx)[0] == 0  # pressed: stand
    sim.AdvanceTo(0.31)  # held down: no further toggles
    assert system.GetOutputPort("gait_command").Eval(ctx)[0] == 0
    meshcat.pad.button_values = [0.0]
    sim.AdvanceTo(0.41)
    meshcat.pad.button_values = [1.0]
    sim.AdvanceTo(0.51)
    assert system.GetOutputPort("gait_command").Eval(ctx)[0] == 2  # pressed again: walk


def test_arm_mode_moves_the_gripper_instead_of_the_base_and_x_switches_the_frame():
    from alma.planning.gamepad import gamepad_to_twist

    lim = GamepadLimits()
    assert np.allclose(
        gamepad_to_twist([0.0, -1.0, 0.0, 1.0], lim),
        [0, 0, 0, lim.gripper_speed, 0, -lim.gripper_speed],
    )
    meshcat = FakeMeshcat()
    system = GamepadCommand(meshcat, toggle=(0, 2), rate_hz=20.0)
    ctx = system.CreateDefaultContext()
    sim = Simulator(system, ctx)
    meshcat.pad = SimpleNamespace(
        index=0, axes=[0.0, -1.0, 0.0, 0.0], button_values=[0.0, 1.0, 0.0]
    )  # B: arm mode
    sim.AdvanceTo(0.06)
    assert np.allclose(system.GetOutputPort("base_velocity_command").Eval(ctx), 0)  # the base stops
    assert system.GetOutputPort("gripper_twist").Eval(ctx)[3] == pytest.approx(lim.gripper_speed)
    assert system.GetOutputPort("gripper_frame").Eval(ctx)[0] == 0
    meshcat.pad.button_values = [0.0, 0.0, 1.0]  # X: the gripper reference's frame I → B
    sim.AdvanceTo(0.11)
    assert system.GetOutputPort("gripper_frame").Eval(ctx)[0] == 1
    meshcat.pad.button_values = [0.0, 1.0, 0.0]  # B again: back to walking
    sim.AdvanceTo(0.16)
    assert system.GetOutputPort("base_velocity_command").Eval(ctx)[0] == pytest.approx(0.5)
    assert np.allclose(system.GetOutputPort("gripper_twist").Eval(ctx), 0)
    meshcat.pad = SimpleNamespace(index=0, axes=[np.nan, np.inf], button_values=[np.nan, np.nan])
    sim.AdvanceTo(0.3)
    assert np.all(np.isfinite(system.GetOutputPort("gripper_twist").Eval(ctx)))
    assert np.all(np.isfinite(system.GetOutputPort("base_velocity_command").Eval(ctx)))
