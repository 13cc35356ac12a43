"""The other gaits in closed loop (planner + WBC on the simulated robot): `pace`, `running_trot`,
`pronk` and `gait_transitions`, plus the planning pieces they need (schedule lead-in, ZMP margins
next to a pace's lateral lines, swing end speeds, per-gait parameters, flight metrics).

Every closed-loop run asserts `tests/locomotion_checks.check_run` (shared with
tests/test_locomotion.py): no fall (the base stays above 0.75 of its nominal height, roll and pitch
below 0.1 rad), no NaN, no clamping (max |tau_d|/limit <= 1 + 1e-6, the torque-limit task's
tolerance, `clamp_ticks` 0), no WBC fallback or QP failure, no joint-limit violation, every planned ZMP sample
inside its support polygon (after t_now, 1 mm tolerance, `LocomotionCore._check_zmp`), no
infeasible COM plan, the achieved mean velocity of each command segment within 0.05 m/s of the
command (`velocity_rms_error` < 0.03 m/s over the segments), and no (spurious) early touchdown on
the flat ground. The default runs are the scenarios' first seconds; the full-length runs are marked
`slow` (`pytest --run-slow`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from alma.planning.config import GAIT_DEFAULTS, GaitParameters, Locomotion, resolve_gait_parameters
from alma.planning.gait import standard_gaits
from alma.planning.gait_schedule import GaitSchedule
from alma.scenario import load_scenario
from tests.locomotion_checks import check_run, contacts, run_scenario, segment

GAITS = standard_gaits()
LEGS = ("LF", "RF", "LH", "RH")
# The robot's nominal stance (x, y) and whole-body COM at rest (the arm shifts it 7.7 cm forward).
FEET = {"LF": (0.363, 0.201), "RF": (0.363, -0.201), "LH": (-0.363, 0.201), "RH": (-0.363, -0.201)}
COM0, GROUND = np.array([0.077, 0.0, 0.533]), 0.036


# ------------------------------------------------------------------ schedule: lead-in
def test_lead_in_holds_full_support_before_the_new_gait_starts():
    sch = GaitSchedule(GAITS["stand"], 0.0)
    sch.advance_to(0.2)
    sch.request_gait(GAITS["pace"], lead_in=0.4)  # from stand: switch at once, then 0.4 s down
    assert sch.gait.name == "pace" and sch.switch_log[-1].time == pytest.approx(0.2)
    phases = sch.support_phases(1.5)
    assert phases[0].stance_legs == LEGS and phases[0].t_end == pytest.approx(0.6)
    assert set(phases[1].stance_legs) == {"RF", "RH"}  # pace phase 0: LF+LH lift off
    assert sch.time_to_liftoff("LF") == pytest.approx(0.4)
    assert sch.time_to_liftoff("RF") == pytest.approx(0.4 + 0.5 * GAITS["pace"].cycle_time)
    for t in np.arange(0.21, 0.6, 0.05):  # stepping agrees with the prediction
        sch.advance_to(t)
        assert all(sch.contact_states().values())
    sch.advance_to(0.61)
    assert sch.stance_legs() == ("RF", "RH")
    with pytest.raises(ValueError, match="lead_in"):
        sch.request_gait(GAITS["trot"], lead_in=-0.1)


def test_lead_in_between_dynamic_gaits_starts_at_the_safe_instant():
    sch = GaitSchedule(GAITS["trot"], 0.0)  # trot cycle 0.8 s
    sch.advance_to(0.3)
    sch.request_gait(GAITS["pace"], lead_in=0.4)
    predicted = sch.support_phases(2.5)
    sch.advance_to(0.79)
    assert sch.gait.name == "trot"
    sch.advance_to(0.8)  # trot's next cycle start, all feet down: switch
    assert sch.gait.name == "pace" and sch.switch_log[-1].time == pytest.approx(0.8)
    full = [ph for ph in predicted if len(ph.stance_legs) == 4 and ph.t_start >= 0.7]
    assert full[0].t_start == pytest.approx(0.72) and full[0].t_end == pytest.approx(1.2)
    sch.advance_to(1.19)
    assert all(sch.contact_states().values())
    sch.advance_to(1.21)
    assert sch.stance_legs() == ("RF", "RH")
    # a request during the lead-in switches at once (all feet are down)
    sch2 = GaitSchedule(GAITS["stand"], 0.0)
    sch2.request_gait(GAITS["pace"], lead_in=0.4)
    sch2.advance_to(0.1)
    sch2.request_gait(GAITS["stand"])
    assert sch2.gait.name == "stand" and sch2.switch_log[-1].time == pytest.approx(0.1)


# ------------------------------------------------------------------ pace: ZMP margins
def _pace_phases(lead_in=0.4):
    sch = GaitSchedule(GAITS["stand"], 0.0)
    sch.request_gait(GAITS["pace"], lead_in=lead_in)
    return [
        (
            ph.t_start,
            ph.t_end,
            np.array([FEET[l] for l in ph.stance_legs]) if ph.stance_legs else None,
        )
        for ph in sch.support_phases(1.2)
    ]


def _solve(phases):
    from alma.planning.com_planner import ComPlanner
    from alma.planning.locomotion import com_planner_params
    from alma.planning.zmp import planned_zmp_violations

    planner = ComPlanner(com_planner_params(Locomotion(), "fixed"))
    plan = planner.solve(
        0.0,
        COM0,
        np.zeros(3),
        np.zeros(3),
        phases,
        [0.0, 0.0],
        0.497 + GROUND,
        ground_height=GROUND,
    )
    return plan, planned_zmp_violations(plan, 0.0, GROUND)


def test_pace_plans_are_feasible_only_with_line_compatible_margins():
    """Root cause of the falling pace: a pace's line supports are *edges* of the 4-foot polygon;
    eroded by the 2 cm margin, that polygon no longer touches them, so the ZMP (continuous) cannot
    pass from one to the other and every plan was infeasible."""
    from alma.planning.support_polygon import SupportPolygon
    from alma.planning.zmp import with_margins

    phases = _pace_phases()
    raw_plan, raw_v = _solve(phases)
    assert not raw_plan.feasible and raw_v.max() > 0.01
    fixed = with_margins(phases, 0.02)
    quads = [p for _, _, p in fixed if isinstance(p, SupportPolygon)]
    assert quads and all(q.kind == "quadrilateral" and q.margin == 0.0 for q in quads)
    plan, v = _solve(fixed)
    assert plan.ok and plan.feasible and v.size > 20 and v.max() <= 1e-3
    # a trot's diagonals cross the middle of the 4-foot polygon: its margin stays
    sch = GaitSchedule(GAITS["trot"], 0.0)
    trot = [
        (ph.t_start, ph.t_end, np.array([FEET[l] for l in ph.stance_legs]))
        for ph in sch.support_phases(1.2)
    ]
    assert all(not isinstance(p, SupportPolygon) for _, _, p in with_margins(trot, 0.02))


# ------------------------------------------------------------------ swing end speeds
def test_swing_leaves_and_reaches_the_ground_at_the_requested_speeds():
    from alma.planning.swing import SwingTrajectory

    p0, p1 = np.array([0.3, 0.2, 0.03]), np.array([0.45, 0.2, 0.03])
    tr = SwingTrajectory(
        p0, p1, 1.0, 0.37, 0.08, ground_height=0.03, liftoff_speed=0.5, touchdown_speed=0.5
    )
    assert tr.evaluate(1.0)[1][2] == pytest.approx(0.5)
    assert tr.evaluate(1.37 - 1e-9)[1][2] == pytest.approx(-0.5, abs=1e-6)
    ts = np.linspace(1.0, 1.37, 741)
    z = np.array([tr.position(t)[2] for t in ts])
    assert z.max() == pytest.approx(0.11, abs=1e-9) and z.min() >= 0.03 - 1e-12  # apex, no dip
    slow = SwingTrajectory(p0, p1, 1.0, 0.37, 0.08, ground_height=0.03)
    assert tr.position(1.02)[2] - 0.03 > 3.0 * (slow.position(1.02)[2] - 0.03)  # clears sooner
    capped = SwingTrajectory(p0, p1, 0.0, 0.2, 0.01, liftoff_speed=10.0)  # capped: monotone rise
    zc = np.array([capped.position(t)[2] for t in np.linspace(0.0, 0.1, 201)])
    assert np.all(np.diff(zc) >= -1e-12) and zc.max() == pytest.approx(0.04, abs=1e-9)
    retarget = tr.retarget(1.1, [0.5, 0.25])
    assert retarget.touchdown_speed == 0.5 and retarget.evaluate(1.37 - 1e-9)[1][
        2
    ] == pytest.approx(-0.5, abs=1e-6)
    with pytest.raises(ValueError):
        SwingTrajectory(p0, p1, 0.0, 0.3, 0.08, liftoff_speed=-1.0)


# ------------------------------------------------------------------ configuration
def test_gait_parameters_resolution_and_validation():
    from alma.planning.locomotion import LocomotionCore, com_planner_params

    cfg = Locomotion(
        gait="pace",
        gaits={"pace": GaitParameters(cycle_time=0.7, lead_in=0.2)},
        com_planner={"w_height": 100.0, "samples_per_phase": 8},
    )
    gp = resolve_gait_parameters(cfg, "pace")
    assert (
        gp.cycle_time == 0.7 and gp.lead_in == 0.2 and gp.feedback_on_cycle_mean is True
    )  # default kept
    assert (
        resolve_gait_parameters(cfg, "running_trot").swing_liftoff_speed
        == GAIT_DEFAULTS["running_trot"].swing_liftoff_speed
    )
    assert resolve_gait_parameters(cfg, "trot").lead_in == GAIT_DEFAULTS["trot"].lead_in == 0.3
    assert resolve_gait_parameters(cfg, "trot").foothold_feedback_gain == 1.0
    core = LocomotionCore(cfg, LEGS)
    assert (
        core.gaits["pace"].cycle_time == 0.7
        and core.gaits["trot"].cycle_time == GAITS["trot"].cycle_time
    )
    params = com_planner_params(cfg, "fixed")
    assert (
        params.w_height == 100.0
        and params.samples_per_phase == 8
        and isinstance(params.samples_per_phase, int)
    )
    for bad, match in (
        (Locomotion(gaits={"gallop": GaitParameters()}), "gallop"),
        (Locomotion(gaits={"pace": GaitParameters(duty_factor=1.5)}), "duty_factor"),
        (Locomotion(gaits={"pace": GaitParameters(lead_in=-1.0)}), "lead_in"),
        (Locomotion(com_planner={"no_such": 1.0}), "no_such"),
        (Locomotion(com_planner={"height_mode": 1.0}), "height_mode"),
    ):
        with pytest.raises(ValueError, match=match):
            LocomotionCore(bad, LEGS)
    s = load_scenario("running_trot")  # typed YAML: per-gait and COM planner overrides load
    assert s.locomotion.gaits["running_trot"].duty_factor == 0.38 and s.locomotion.com_planner == {
        "w_height": 100.0
    }


# ------------------------------------------------------------------ metrics
def test_flight_metrics_from_foot_clearance(robot):
    from alma.metrics_locomotion import flight_metrics

    plant, _, model = robot
    q = model.q_nominal.copy()
    x = np.zeros((plant.num_positions() + plant.num_velocities(), 200))
    x[: plant.num_positions()] = q[:, None]
    lowest = (
        min(plant.CalcPointsPositions(*_foot(plant, model, q, leg))[2, 0] for leg in model.legs)
        - model.foot_radius
    )
    x[6] -= lowest  # feet exactly on the ground ...
    x[6, 50:100] += 0.02  # ... except a 2 cm hop for 50 of 200 samples
    times = np.arange(200) * 0.0025
    m = flight_metrics(times, x)
    assert m["flight_fraction"] == pytest.approx(50 / 199, abs=1e-9)
    assert m["flight_phases"] == 1 and m["flight_mean_duration_s"] == pytest.approx(0.125)


def _foot(plant, model, q, leg):
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q)
    return (
        ctx,
        plant.GetFrameByName(model.foot_frames[leg]),
        np.asarray(model.foot_sphere_center).reshape(3, 1),
        plant.world_frame(),
    )


def test_velocity_metric_uses_whole_gait_cycles():
    """A pace sways +-4 cm: a mean over a non-integer number of cycles would be biased."""
    from alma.metrics_locomotion import compute_locomotion_metrics
    from alma.scenario import Scenario

    # the next command comes after the end of the run (a shortened run): cut at the run's end
    s = Scenario(locomotion=Locomotion(gait="pace", commands=[_cmd(0.0, 0.4), _cmd(10.0, 0.0)]))
    T = GAITS["pace"].cycle_time
    times = np.arange(0.0, 4.05, 0.0025)
    x = np.zeros((49, len(times)))
    x[0] = 1.0  # identity quaternion
    x[4] = 0.4 * times
    x[5] = 0.04 * np.sin(2 * math.pi * times / T)
    seg = compute_locomotion_metrics(s, times, x)["velocity_segments"][0]
    assert seg["t1"] == pytest.approx(1.0 + 3 * T)  # 3 whole cycles of the 3 s after settling
    assert seg["achieved"][0] == pytest.approx(0.4, abs=1e-9) and abs(seg["achieved"][1]) < 1e-3


def _cmd(t, vx, gait=""):
    from alma.planning.config import VelocityCommand

    return VelocityCommand(t=t, vx=vx, gait=gait)


# ------------------------------------------------------------------ closed loop
def test_pace_short():
    """`pace`, first 5 s: 0.5 m/s from t = 2 s, measured over [3, 4.6] s (two cycles)."""
    r = run_scenario("pace", 5.0)
    m = check_run(r, v_rms=0.009)  # measured 0.0031 m/s
    assert segment(m, 3.0)[0] == pytest.approx(0.5, abs=0.03)
    c = contacts(r)
    assert np.array_equal(c[0], c[2]) and np.array_equal(c[1], c[3])  # lateral pairs
    assert (c[0] & ~c[1]).any() and (c[1] & ~c[0]).any()  # both single-pair supports occur
    y = r.built.judged_state_log.FindLog(r.simulator.get_context()).data()[5, 1200:]
    assert 0.03 < y.max() - y.min() < 0.15  # the lateral sway a pace needs, and no more


@pytest.mark.slow
def test_pace_full():
    r = run_scenario("pace")
    m = check_run(r, v_rms=0.006)  # measured 0.0020 m/s (README)
    assert m["distance_travelled_m"] > 2.0


def test_running_trot_short():
    """`running_trot`, first 5 s: visible flight phases (all four feet > 1 mm up) at 0.6 m/s."""
    r = run_scenario("running_trot", 5.0)
    m = check_run(r)
    assert segment(m, 3.0)[0] == pytest.approx(0.6, abs=0.05)
    assert (
        m["flight_fraction"] > 0.08
        and m["flight_phases"] >= 10
        and m["flight_mean_duration_s"] > 0.03
    )
    c = contacts(r)
    assert np.array_equal(c[0], c[3]) and np.array_equal(c[1], c[2])  # diagonal pairs
    assert (~c.any(axis=0)).any()  # planned flight


@pytest.mark.slow
def test_running_trot_full():
    m = check_run(run_scenario("running_trot"))
    assert m["flight_fraction"] > 0.08 and m["flight_phases"] >= 20


def test_pronk_in_place_and_forward():
    """`pronk`, first 6 s: in place, then 0.3 m/s forward; a flight phase every cycle."""
    r = run_scenario("pronk", 6.0)
    m = check_run(r, v_tol=0.03, v_rms=0.012)  # measured 0.0039 m/s
    vx, vy, _ = segment(m, 1.0)
    assert abs(vx) < 0.01 and abs(vy) < 0.01  # in place (measured −0.003 m/s, 0.000)
    assert segment(m, 4.0)[0] == pytest.approx(0.3, abs=0.03)
    assert (
        m["flight_fraction"] > 0.15
        and m["flight_phases"] >= 9
        and m["flight_mean_duration_s"] > 0.08
    )
    c = contacts(r)
    assert all(np.array_equal(c[0], c[i]) for i in (1, 2, 3))  # all legs together


@pytest.mark.slow
def test_pronk_full():
    m = check_run(run_scenario("pronk"), v_tol=0.03, v_rms=0.0105)  # measured 0.0035 m/s
    assert m["flight_phases"] >= 14


def _check_switches(r, expected):
    core = r.built.references.core
    log = core.schedule.switch_log
    assert [(e.from_gait, e.to_gait) for e in log] == expected
    times = r.built.logs["contact_state"].FindLog(r.simulator.get_context()).sample_times()
    c = contacts(r)
    for e in log:  # every switch at a safe instant, all feet down; the new gait's lead-in kept
        k = np.searchsorted(times, e.time)
        assert c[:, max(k - 1, 0)].all() and c[:, k].all()
        lead = core.gait_params[e.to_gait].lead_in
        window = (times > e.time + 0.01) & (times < e.time + lead - 0.01)
        assert c[:, window].all()
        assert e.time >= e.requested_at - 1e-9


def test_gait_transitions_short():
    """`gait_transitions`, first 9 s: stand -> trot -> pace -> trot while walking at 0.3 m/s."""
    r = run_scenario("gait_transitions", 9.0)
    m = check_run(r)
    _check_switches(r, [("stand", "trot"), ("trot", "pace"), ("pace", "trot")])
    for t0 in (2.0, 5.0):
        assert segment(m, t0)[0] == pytest.approx(0.3, abs=0.03)


@pytest.mark.slow
def test_gait_transitions_full():
    r = run_scenario("gait_transitions")
    m = check_run(r, v_rms=0.027)  # measured 0.0094 m/s (README)
    _check_switches(
        r,
        [
            ("stand", "trot"),
            ("trot", "pace"),
            ("pace", "trot"),
            ("trot", "stand"),
            ("stand", "pace"),
            ("pace", "stand"),
        ],
    )
