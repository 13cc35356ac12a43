"""Closed-loop locomotion: the planner (gait schedule, footholds, ZMP COM plan, swing legs)
drives the WBC on the simulated robot and the base follows the velocity commands.

Every closed-loop run asserts `tests/locomotion_checks.check_run` (shared with tests/test_gaits.py):
no fall, no NaN, no clamping (demanded torques within their limits), no WBC fallback / QP failure /
joint-limit violation, every planned ZMP sample inside its support polygon and the physical ZMP
near it, no failed or infeasible COM plan, the velocity of each command segment within 0.05 m/s
(`velocity_rms_error` within ~3× of the run's measured figure), and no early touchdown on flat
ground. `trot_step_up` checks the early touchdown detection where it must fire.
"""

from __future__ import annotations

import numpy as np
import pytest

from alma.scenario import load_scenario
from tests.locomotion_checks import check_run, contacts, run_scenario, segment


def test_trot_forward_short():
    """Short form of `trot`: the first 7 s (0.5 m/s forward from t = 2 s, after the 0.3 s
    lead-in from stand)."""
    m = check_run(run_scenario("trot", 7.0), v_rms=0.006)  # measured 0.0018 m/s
    vx, vy, wz = segment(m, 3.0)
    assert vx == pytest.approx(0.5, abs=0.05) and abs(vy) < 0.05 and abs(wz) < 0.05
    assert m["max_roll_rad"] < 0.05 and m["max_pitch_rad"] < 0.05


@pytest.mark.slow
def test_trot_full():
    m = check_run(run_scenario("trot"))  # velocity_rms_error 0.018 m/s
    assert (
        m["cop_zmp_rms_error_m"] < 0.039 and m["cop_support_max_violation_m"] < 0.0096
    )  # 1.3 cm, 3.2 mm
    assert m["velocity_tracking_rms_error"] < 0.05 and m["yaw_rate_tracking_rms_error"] < 0.05
    vx, vy, wz = segment(m, 8.0)
    assert vy == pytest.approx(0.3, abs=0.05)
    vx, vy, wz = segment(m, 12.0)
    assert wz == pytest.approx(0.5, abs=0.05)


def test_static_walk_short():
    """Short form of `static_walk`: 6 s at 0.2 m/s, never fewer than three feet down."""
    result = run_scenario("static_walk", 6.0)
    m = check_run(result, v_rms=0.007)  # measured 0.0024 m/s
    vx, vy, _ = segment(m, 2.0)
    assert vx == pytest.approx(0.2, abs=0.03) and abs(vy) < 0.03
    assert contacts(result).sum(axis=0).min() >= 3


def test_push_recovery():
    """150 N for 0.15 s (22.5 N·s) on the base from the front, side and back while trotting:
    the plan restarts from the measured state and the robot catches itself."""
    result = run_scenario("push_recovery")
    check_run(result, v_rms=0.019)  # measured 0.0063 m/s
    # The pushes really moved it: within 2 s of each push the base is carried > 5 cm off (a
    # 22.5 N·s push on the 55 kg robot is a 0.4 m/s kick; measured 9, 20, 9 cm), and then it
    # stands its ground (the command is zero throughout).
    log = result.built.judged_state_log.FindLog(result.simulator.get_context())
    X, t = log.data(), log.sample_times()
    for push in load_scenario("push_recovery").pushes:
        k0 = np.searchsorted(t, push.t)
        window = (t >= push.t) & (t < push.t + 2.0)
        assert np.hypot(X[4, window] - X[4, k0], X[5, window] - X[5, k0]).max() > 0.05, push
    assert abs(X[4, -1] - X[4, -400]) < 0.02 and abs(X[5, -1] - X[5, -400]) < 0.02


def test_trot_step_up_detects_early_touchdowns():
    """`trot_step_up`: trotting at 0.3 m/s onto an unseen 4 cm step. Every swing aims at the
    ground the stance feet stand on; a foot coming down on the step meets it > 50 ms early.
    The detector sees it in the estimated foot force (from the measured joint torques) and the
    stalled foot, and the schedule puts the leg in stance at once -- only over the step."""
    result = run_scenario("trot_step_up", 5.5)  # all four feet are up by t = 4.7 s
    m = check_run(
        result, early_touchdowns=None, cop_outside=None, v_rms=0.027
    )  # (a foot lands on the step early)
    events = m["early_touchdown_events"]
    edge = 1.57 - 1.0  # the step's near edge (scenario: 2 m long, centred at x = 1.57)
    assert len(events) >= 6, events  # measured: 10 (front feet climbing, then the hind feet)
    assert {e["leg"] for e in events} >= {"LF", "RF"} and {e["leg"] for e in events} & {"LH", "RH"}
    radius = result.built.station.model.foot_radius
    for e in events:
        assert e["source"] == "force" and e["force"] >= 40.0
        # on the step, 4 cm up: the foot's sphere (r = 3.1 cm) reaches past the near edge (a
        # hind foot may land on the edge itself: with the filter, RH at x = 0.544, 0.544 on the
        # truth too, its sphere on the corner)
        assert e["position"][0] + radius > edge and e["height"] > 0.03
        assert e["remaining"] > 0.05  # well before the planned touchdown
    # The schedule switched: the leg's planned contact is on from the detection on.
    c = contacts(result)
    times = (
        result.built.logs["contact_state"].FindLog(result.simulator.get_context()).sample_times()
    )
    legs = result.built.references.model.legs
    for e in events:
        k = np.searchsorted(times, e["time"] - 1e-9)
        assert (
            not c[legs.index(e["leg"]), k - 2] and c[legs.index(e["leg"]), k + 1 : k + 8].all()
        ), e
    core = result.built.references.runtime(
        result.simulator.get_context()
    )  # it ends with all four feet up on the step
    assert all(p[2] > core.ground0 + 0.03 for p in core.stance_points.values()), core.stance_points


def test_pushes_are_applied_only_in_their_window():
    from alma.robot.model import load_robot_model
    from alma.station.sim.disturbances import Push, PushGenerator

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
    x = built.judged_state_log.FindLog(sim.get_context()).data()
    assert abs(x[4, -1]) < 0.05 and x[6, -1] > 0.45  # trotting in place, not walking off
    with pytest.raises(ValueError, match="--meshcat"):
        build(load_scenario("trot"), gamepad=True)
