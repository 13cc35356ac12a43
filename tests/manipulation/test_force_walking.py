"""Force-triggered walking: the law on its own (threshold, deadband, saturation, smoothing,
timeout, direction in the base-yaw frame) and the LeafSystem with fixed inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from alma.manipulation.config import ForceWalkingConfig
from alma.manipulation.force_walking import ForceTriggeredWalking, ForceWalkingCore, base_yaw

CFG = ForceWalkingConfig(
    rate_hz=100.0,
    threshold=10.0,
    deadband=6.0,
    gain=0.02,
    max_speed=0.3,
    max_acceleration=0.5,
    force_time_constant=0.0,
    timeout=1.0,
    enable_after=0.0,
)


def run(core, forces, yaw=0.0, t0=0.0, s=None):
    """Steps the core through a list of (duration, force) pieces; returns the states."""
    s = s or core.initial()
    t, out = t0, []
    for duration, f in forces:
        for _ in range(int(round(duration / core.dt))):
            t += core.dt
            s = core.step(s, t, np.r_[f, 0.0], yaw)
            out.append((t, s))
    return out


def test_below_the_threshold_it_stands():
    core = ForceWalkingCore(CFG)
    states = run(core, [(2.0, [9.0, 0.0])])
    assert not any(s.walking for _, s in states)
    assert all(np.all(s.command == 0) for _, s in states)


def test_above_the_threshold_it_walks_in_the_force_direction_smoothly():
    core = ForceWalkingCore(CFG)
    f = np.array([12.0, 9.0])  # 15 N at 36.87°
    states = run(core, [(3.0, f)])
    assert states[0][1].walking
    speed = CFG.gain * (15.0 - CFG.deadband)
    np.testing.assert_allclose(states[-1][1].command[:2], speed * f / 15.0, atol=1e-9)
    # rate-limited: no component moves faster than max_acceleration
    cmds = np.array([s.command for _, s in states])
    assert np.abs(np.diff(cmds, axis=0)).max() <= CFG.max_acceleration * core.dt + 1e-12
    assert np.abs(cmds[0, :2]).max() <= CFG.max_acceleration * core.dt + 1e-12


def test_the_command_is_in_the_base_yaw_frame():
    core = ForceWalkingCore(CFG)
    states = run(core, [(3.0, [0.0, 20.0])], yaw=math.pi / 2)  # pulled along W's y = the base's x
    vx, vy, wz = states[-1][1].command
    assert vx == pytest.approx(CFG.gain * 14.0) and abs(vy) < 1e-9 and wz == 0.0


def test_speed_saturates():
    core = ForceWalkingCore(CFG)
    states = run(core, [(3.0, [100.0, 0.0])])
    assert states[-1][1].command[0] == pytest.approx(CFG.max_speed)


def test_deadband_and_timeout_back_to_stand():
    core = ForceWalkingCore(CFG)
    states = run(
        core, [(2.0, [15.0, 0.0]), (1.0, [8.0, 0.0])]
    )  # then between deadband and threshold
    assert states[-1][1].walking and states[-1][1].command[0] == pytest.approx(CFG.gain * 2.0)
    later = run(core, [(3.0, [3.0, 0.0])], t0=states[-1][0], s=states[-1][1])  # released
    stopped = [t for t, s in later if np.all(s.command == 0)]
    stood = [t for t, s in later if not s.walking]
    assert stopped and stood
    # stands `timeout` after the force fell below the deadband (not before), once at rest
    assert stood[0] - states[-1][0] == pytest.approx(CFG.timeout, abs=2 * core.dt)


def test_force_ignored_before_enable_and_when_not_finite():
    core = ForceWalkingCore(ForceWalkingConfig(**{**CFG.__dict__, "enable_after": 1.0}))
    early = run(core, [(0.9, [50.0, 0.0])])
    assert not any(s.walking for _, s in early)
    s = run(core, [(0.5, [50.0, 0.0])], t0=1.0)[-1][1]
    held = core.step(s, 1.6, np.array([np.nan, 0.0, 0.0]), 0.0)
    np.testing.assert_array_equal(held.force, s.force)


def test_yaw_gain_turns_towards_the_pull():
    core = ForceWalkingCore(ForceWalkingConfig(**{**CFG.__dict__, "yaw_gain": 1.0}))
    wz = run(core, [(3.0, [0.0, 20.0])])[-1][1].command[2]
    assert wz == pytest.approx(CFG.max_yaw_rate)  # pulled to the left: turn left, limited


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="deadband"):
        ForceWalkingCore(ForceWalkingConfig(threshold=5.0, deadband=6.0))
    with pytest.raises(ValueError, match="gain"):
        ForceWalkingCore(ForceWalkingConfig(gain=0.0))


def test_leaf_system_commands_the_planner(robot):
    _, _, model = robot
    system = ForceTriggeredWalking(
        ForceWalkingConfig(enable_after=0.0), ("stand", "static_walk", "trot")
    )
    ctx = system.CreateDefaultContext()
    forces = np.zeros(18)
    forces[15:18] = [0.0, -30.0, -32.0]  # pulled to the right (and the payload's weight)
    system.GetInputPort("contact_forces").FixValue(ctx, forces)
    x = np.zeros(model.nq + model.nv)
    x[0:4] = [math.cos(0.25), 0.0, 0.0, math.sin(0.25)]  # yaw 0.5 rad
    system.GetInputPort("estimated_state").FixValue(ctx, x)
    assert base_yaw(x[0:4]) == pytest.approx(0.5)
    sim = Simulator(system, ctx)
    sim.AdvanceTo(2.0)
    v = system.GetOutputPort("base_velocity_command").Eval(ctx)
    assert system.GetOutputPort("gait_command").Eval(ctx)[0] == 2.0  # trot
    speed = min(0.02 * (30.0 - 8.0), 0.3)
    np.testing.assert_allclose(v[:2], speed * np.array([-math.sin(0.5), -math.cos(0.5)]), atol=1e-6)
    status = system.GetOutputPort("status").Eval(ctx)
    assert status[0] == 1.0 and status[1] == pytest.approx(30.0, rel=1e-3)
    with pytest.raises(ValueError, match="unknown gait"):
        ForceTriggeredWalking(ForceWalkingConfig(walk_gait="gallop"), ("stand", "trot"))
