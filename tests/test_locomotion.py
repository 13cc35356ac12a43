"""Closed-loop locomotion: the planner (gait schedule, footholds, ZMP COM plan, swing legs)
drives the WBC on the simulated robot and the base follows the velocity commands."""

from __future__ import annotations

import pytest

from alma.run import RunOptions, run
from alma.scenario import load_scenario


def achieved(metrics, t0):
    return next(s for s in metrics["velocity_segments"] if abs(s["t0"] - t0) < 1e-6)["achieved"]


def test_trot_forward_short():
    """Short form of `trot`: the first 7 s (0.5 m/s forward)."""
    m = run(load_scenario("trot"), RunOptions(duration=7.0)).metrics
    assert m["fell"] is False and m["nan_count"] == 0 and m["joint_limit_violations"] == 0
    assert m["qp_failures"] == 0 and m["fallback_ticks"] == 0 and m["torque_limit_violations"] == 0
    vx, vy, wz = achieved(m, 3.0)
    assert vx == pytest.approx(0.5, abs=0.05) and abs(vy) < 0.05 and abs(wz) < 0.05
    assert m["max_roll_rad"] < 0.05 and m["max_pitch_rad"] < 0.05
    assert m["com_plan_failures"] == 0


@pytest.mark.slow
def test_trot_full():
    m = run(load_scenario("trot"), RunOptions()).metrics
    assert m["fell"] is False and m["fallback_ticks"] == 0
    assert m["velocity_tracking_rms_error"] < 0.05 and m["yaw_rate_tracking_rms_error"] < 0.05
    vx, vy, wz = achieved(m, 8.0)
    assert vy == pytest.approx(0.3, abs=0.05)
    vx, vy, wz = achieved(m, 12.0)
    assert wz == pytest.approx(0.5, abs=0.05)


def test_static_walk_short():
    """Short form of `static_walk`: 6 s at 0.2 m/s, never fewer than three feet down."""
    result = run(load_scenario("static_walk"), RunOptions(duration=6.0))
    m = result.metrics
    assert m["fell"] is False and m["fallback_ticks"] == 0 and m["qp_failures"] == 0
    vx, vy, _ = achieved(m, 2.0)
    assert vx == pytest.approx(0.2, abs=0.03) and abs(vy) < 0.03
    contact = result.built.logs["contact_state"].FindLog(result.simulator.get_context()).data()[:4]
    assert contact.sum(axis=0).min() >= 3


def test_push_recovery():
    """150 N for 0.15 s (22.5 N·s) on the base from the front, side and back while trotting:
    the plan restarts from the measured state and the robot catches itself."""
    result = run(load_scenario("push_recovery"), RunOptions())
    m = result.metrics
    assert m["fell"] is False and m["fallback_ticks"] == 0 and m["qp_failures"] == 0
    assert m["max_roll_rad"] < 0.2 and m["max_pitch_rad"] < 0.2
    # The pushes really moved it: the base ends displaced, and then stands its ground.
    X = result.built.state_log.FindLog(result.simulator.get_context()).data()
    assert abs(X[4, -1]) + abs(X[5, -1]) > 0.1
    assert abs(X[4, -1] - X[4, -400]) < 0.02 and abs(X[5, -1] - X[5, -400]) < 0.02


def test_pushes_are_applied_only_in_their_window():
    from alma.station.disturbances import Push, PushGenerator
    from alma.robot.model import load_robot_model

    plant, _, _ = load_robot_model()
    gen = PushGenerator(plant, [Push(t=1.0, duration=0.2, force=[0.0, 10.0, 0.0])])
    ctx = gen.CreateDefaultContext()
    for t, n in ((0.99, 0), (1.0, 1), (1.19, 1), (1.2, 0)):
        ctx.SetTime(t)
        forces = gen.GetOutputPort("spatial_forces").Eval(ctx)
        assert len(forces) == n
        if n:
            assert list(forces[0].F_Bq_W.translational()) == [0.0, 10.0, 0.0]
    with pytest.raises(ValueError, match="pushes"):
        PushGenerator(plant, [Push(force=[float("nan"), 0, 0])])


def test_gamepad_wiring_without_a_gamepad_stands_in_place():
    """`alma run trot --meshcat --gamepad` with no gamepad on the page: zero command."""
    from pydrake.geometry import Meshcat
    from pydrake.systems.analysis import Simulator

    from alma.diagram import build

    built = build(load_scenario("trot"), meshcat=Meshcat(), gamepad=True)
    sim = Simulator(built.diagram)
    sim.Initialize()
    sim.AdvanceTo(1.5)
    x = built.state_log.FindLog(sim.get_context()).data()
    assert abs(x[4, -1]) < 0.05 and x[6, -1] > 0.45  # trotting in place, not walking off
    with pytest.raises(ValueError, match="--meshcat"):
        build(load_scenario("trot"), gamepad=True)
