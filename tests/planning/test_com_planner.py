"""Tests for alma.planning.com_planner (receding-horizon ZMP COM planner)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import alma.planning.com_problem as com_problem
from alma.planning.com_planner import ComPlanner, ComPlannerParams, PlanSegment, build_segments
from alma.planning.com_problem import ComProblem
from alma.planning.com_spline import HERMITE5, QuinticSpline, monomials
from alma.planning.gait import standard_gaits
from alma.planning.gait_schedule import GaitSchedule
from alma.planning.support_polygon import centroid, support_polygon

G = 9.81
H_NOM = 0.5
MARGIN = 0.02
HIPS = {"LF": (0.35, 0.2), "RF": (0.35, -0.2), "LH": (-0.35, 0.2), "RH": (-0.35, -0.2)}
QUAD = support_polygon(list(HIPS.values()), MARGIN)
QUAD0 = support_polygon(list(HIPS.values()), 0.0)  # unshrunk: the physical support
# gait -> schedule origin shift so that t = 0 lies inside a support phase we start from
OFFSET = {"trot": 0.36, "static_walk": 0.9, "running_trot": 0.09, "pronk": 0.27}


def gait_phases(name, t_now, v, horizon=1.3, margin=MARGIN):
    """Phases of a standard gait (GaitSchedule) with footholds under the hips at mid-stance of
    a COM moving at ``v`` from the origin at t = 0 (a consistent, feasible foothold plan)."""
    g, off = standard_gaits()[name], OFFSET[name]
    sch = GaitSchedule(g, t_start=-off)
    sch.advance_to(t_now)
    out = []
    for ph in sch.support_phases(horizon):
        tm, pts = 0.5 * (ph.t_start + ph.t_end), []
        for leg in ph.stance_legs:
            d, T = g.duty(leg), g.cycle_time
            phi = ((tm + off) / T - g.touchdown(leg)) % 1.0
            t_mid = tm - phi * T + 0.5 * d * T if d < 1.0 else tm
            pts.append((HIPS[leg][0] + v[0] * t_mid, HIPS[leg][1] + v[1] * t_mid))
        out.append((ph.t_start, ph.t_end, support_polygon(pts, margin) if pts else None))
    return out


def start_state(phases, v):
    c = centroid(phases[0][2].vertices)
    return np.array([c[0], c[1], H_NOM]), np.array([v[0], v[1], 0.0]), np.zeros(3)


def dense_times(plan, n=1500):
    return np.linspace(plan.start_time, plan.end_time, n)


def sample_points(plan):
    """(t, polygon) of the constraint samples (end points of every stance segment included)."""
    return [(t, plan.polygon_at(t)) for t in plan.sample_times if plan.polygon_at(t) is not None]


def assert_zmp_inside_dense(plan, tol=MARGIN):
    """Force-weighted ZMP violation (metres when z'' = 0) against the shrunk polygons, densely;
    the margin is the tolerance (i.e. inside the physical support between the samples)."""
    v = plan.zmp_violation(dense_times(plan))
    assert np.max(v) <= tol, np.max(v)


def assert_c2(plan, tol=1e-9):
    sp = plan.spline
    for k in range(len(sp.durations) - 1):
        c0, c1, T0, T1 = (
            sp.coefficients[k],
            sp.coefficients[k + 1],
            sp.durations[k],
            sp.durations[k + 1],
        )
        for order in range(3):
            left = c0 @ monomials(1.0, order)[0] / T0**order
            right = c1 @ monomials(0.0, order)[0] / T1**order
            assert np.allclose(left, right, rtol=0, atol=tol * max(1.0, np.abs(left).max())), (
                k,
                order,
                left - right,
            )


def assert_starts_at(plan, p0, v0, a0):
    p, v, a = plan.evaluate(plan.start_time)
    assert np.abs(p - p0).max() <= 1e-12
    assert np.abs(v - v0).max() <= 1e-12
    assert np.abs(a - a0).max() <= 1e-12


# -- splines -----------------------------------------------------------------------------------
def test_hermite_basis_interpolates_end_states():
    E = np.vstack([monomials(s, k) for s in (0.0, 1.0) for k in range(3)])
    assert np.array_equal(E @ HERMITE5, np.eye(6))


def test_plan_matches_drake_piecewise_polynomial():
    ph = gait_phases("trot", 0.0, (0.4, 0.0))
    plan = ComPlanner().solve(0.0, *start_state(ph, (0.4, 0.0)), ph, (0.4, 0.0), H_NOM)
    pp = plan.to_piecewise_polynomial()
    ts = np.linspace(plan.start_time, plan.end_time, 37)
    for order in range(3):
        drake = np.array([pp.EvalDerivative(t, order).ravel() for t in ts])
        assert np.allclose(drake, plan.spline.evaluate(ts, order), atol=1e-9)
    assert pp.start_time() == plan.start_time and pp.end_time() == plan.end_time


def test_spline_states_match_evaluate():
    ph = gait_phases("pronk", 0.0, (0.3, 0.0))
    plan = ComPlanner().solve(0.0, *start_state(ph, (0.3, 0.0)), ph, (0.3, 0.0), H_NOM)
    ts = np.linspace(plan.start_time - 0.1, plan.end_time + 0.1, 57)
    st_ = plan.spline.states(ts)
    for order in range(3):
        assert np.allclose(st_[:, :, order], plan.spline.evaluate(ts, order), atol=1e-12)


def test_spline_clamps_outside_its_range():
    sp = QuinticSpline([0.0, 1.0], np.arange(18.0).reshape(1, 3, 6))
    assert np.array_equal(sp.evaluate(-5.0), sp.evaluate(0.0))
    assert np.array_equal(sp.evaluate(7.0, 2), sp.evaluate(1.0, 2))


# -- phases ------------------------------------------------------------------------------------
def test_build_segments_clips_splits_and_merges():
    P = ComPlannerParams(horizon=1.2, max_segment_duration=0.4, min_phase_duration=0.01)
    pts = list(HIPS.values())
    phases = [(-0.5, 0.103, pts), (0.103, 0.108, None), (0.108, 0.6, QUAD), (0.6, 5.0, None)]
    segs = build_segments(0.1, phases, P)
    assert segs[0].t_start == 0.1 and segs[-1].t_end == pytest.approx(1.3)
    assert all(a.t_end == b.t_start for a, b in zip(segs, segs[1:]))
    assert all(s.t_end - s.t_start <= 0.4 + 1e-12 for s in segs)
    # the 3 ms stub of the first phase goes to its successor (flight, 5 ms, is then absorbed)
    assert segs[0].polygon is QUAD and not any(s.is_flight for s in segs if s.t_end <= 0.6)
    assert segs[-1].is_flight
    # contact points are turned into a polygon with the planner's margin
    seg = build_segments(0.0, [(0.0, 1.0, pts)], P)[0]
    assert seg.polygon.kind == "quadrilateral" and seg.polygon.margin == P.zmp_margin
    with pytest.raises(TypeError):
        build_segments(0.0, [(0.0, 1.0, "quadrilateral")], P)
    with pytest.raises(ValueError):
        build_segments(2.0, [(0.0, 1.0, QUAD)], P)


# -- standing ------------------------------------------------------------------------------------
def test_standing_at_rest_stays_at_rest():
    p0 = np.array([*centroid(QUAD.vertices), H_NOM])
    plan = ComPlanner().solve(0.0, p0, np.zeros(3), np.zeros(3), [(0.0, 2.0, QUAD)], (0, 0), H_NOM)
    assert plan.ok and plan.feasible and not plan.fallback
    ts = dense_times(plan)
    assert np.abs(plan.position(ts) - p0).max() < 1e-6
    assert np.abs(plan.velocity(ts)).max() < 1e-6
    assert QUAD.contains(plan.zmp(ts), tol=1e-6).all()
    assert len(plan.segments) == 3  # the 1.2 s phase is split into max_segment_duration pieces


@settings(max_examples=12, deadline=None)
@given(
    st.floats(-0.1, 0.1),
    st.floats(-0.08, 0.08),
    st.floats(-0.3, 0.3),
    st.floats(-0.3, 0.3),
    st.floats(-0.04, 0.04),
)
def test_standing_from_offset_converges_with_zmp_inside(x, y, vx, vy, dz):
    planner = ComPlanner()
    t, p, v, a = 0.0, np.array([x, y, H_NOM + dz]), np.array([vx, vy, 0.0]), np.zeros(3)
    c = centroid(QUAD.vertices)
    for _ in range(60):  # re-plan every 50 ms from the (perfectly tracked) plan's state
        plan = planner.solve(t, p, v, a, [(t, t + 5.0, QUAD)], (0.0, 0.0), H_NOM)
        assert plan.ok and plan.feasible, plan.message
        assert_starts_at(plan, p, v, a)
        assert_zmp_inside_dense(plan)
        t += 0.05
        p, v, a = plan.evaluate(t)
    assert np.linalg.norm(p[:2] - c) < 0.1 * max(np.hypot(x, y), 0.02) + 2e-3
    assert abs(p[2] - H_NOM) < 1e-3 and np.linalg.norm(v) < 0.01


# -- trot --------------------------------------------------------------------------------------
@settings(max_examples=12, deadline=None)
@given(st.floats(0.0, 0.6), st.floats(-0.15, 0.15))
def test_trot_tracks_velocity_with_zmp_on_the_lines(vx, vy):
    v = (vx, vy)
    ph = gait_phases("trot", 0.0, v)
    p0, v0, a0 = start_state(ph, v)
    P = ComPlannerParams()
    plan = ComPlanner(P).solve(0.0, p0, v0, a0, ph, v, H_NOM)
    assert plan.ok and plan.feasible, plan.message
    assert_starts_at(plan, p0, v0, a0)
    assert_c2(plan)
    kinds = {s.polygon.kind for s in plan.segments}
    assert kinds == {"line", "quadrilateral"}
    T = plan.end_time - plan.start_time
    v_avg = (plan.position(plan.end_time) - p0)[:2] / T
    assert np.allclose(v_avg, v, atol=0.05)
    for t, poly in sample_points(plan):
        assert poly.violation(plan.zmp(t)) <= 1e-6  # line: lateral band of 1 mm, end caps
    assert_zmp_inside_dense(plan)
    assert np.abs(plan.position(dense_times(plan))[:, 2] - H_NOM).max() < 0.01


def test_trot_receding_horizon_closed_loop():
    v = (0.5, 0.0)
    ph = gait_phases("trot", 0.0, v)
    planner = ComPlanner()
    plan = planner.solve(0.0, *start_state(ph, v), ph, v, H_NOM)
    times, iters = [], []
    for i in range(1, 41):  # 25 Hz re-planning, warm-started (real-time iteration)
        t = 0.04 * i
        p, vel, a = plan.evaluate(t)
        ph = gait_phases("trot", t, v)
        plan = planner.solve(t, p, vel, a, ph, v, H_NOM)
        assert plan.ok and plan.feasible and plan.iterations >= 1, plan.message
        assert_zmp_inside_dense(plan)
        times.append(plan.solve_time)
        iters.append(plan.iterations)
    assert p[0] == pytest.approx(
        0.5 * t + centroid(gait_phases("trot", 0, v)[0][2].vertices)[0], abs=0.03
    )
    # real-time iteration: one QP per re-plan unless the linearisation error exceeds the
    # feasibility tolerance; the 0.8 s trot cycle is 20 re-plans, so structures repeat
    assert np.median(iters) == 1 and max(iters) <= ComPlannerParams().sqp_iterations_max
    assert planner.structure_hits > 0
    print(
        f"trot 1.2 s horizon ({len(plan.segments)} segments): median solve "
        f"{1e3 * np.median(times):.2f} ms, max {1e3 * np.max(times):.2f} ms"
    )


def test_structure_cache_gives_the_same_plans():
    v = (0.4, 0.05)
    planners = [ComPlanner(ComPlannerParams(structure_cache=n)) for n in (256, 0)]
    ph = gait_phases("trot", 0.0, v)
    plans = [pl.solve(0.0, *start_state(ph, v), ph, v, H_NOM) for pl in planners]
    rng = np.random.default_rng(1)
    for i in range(1, 50):  # two trot cycles at 30 Hz: the durations repeat
        t = i / 30.0
        ph = gait_phases("trot", t, v)
        p, vel, a = plans[0].evaluate(t)
        vel = vel + rng.normal(0.0, 0.02, 3)
        plans = [pl.solve(t, p, vel, a, ph, v, H_NOM) for pl in planners]
        ts = dense_times(plans[0], 200)
        assert np.abs(plans[0].position(ts) - plans[1].position(ts)).max() < 1e-8
        assert plans[0].feasible == plans[1].feasible
    assert planners[0].structure_hits > 10 and planners[1].structure_hits == 0


def test_zmp_constraint_gradient_matches_finite_differences():
    v = (0.5, 0.0)
    ph = gait_phases("running_trot", 0.0, v)
    P = ComPlannerParams()
    prob = ComProblem(P, 0.0, list(start_state(ph, v)), build_segments(0.0, ph, P), v, H_NOM, 0.0)
    assert prob.nonlinear
    y = prob.cold_start() + np.random.default_rng(0).normal(0.0, 0.05, prob.ny)
    C, c = prob.constraints(y)
    nz = len(prob.rs)
    f0 = prob._row_residuals(y)[0]
    eps = 1e-6
    J = np.column_stack([(prob._row_residuals(y + eps * e)[0] - f0) / eps for e in np.eye(prob.ny)])
    assert np.abs(C[:nz] - J).max() < 1e-4 * max(1.0, np.abs(J).max())
    assert np.allclose(C[:nz] @ y - c[:nz], f0, atol=1e-12)  # linearisation exact at y
    # bound rows are linear: C y - c is the exact residual (all of them in the free mode)
    assert len(prob.b_const) == 0
    assert np.allclose(C[nz:] @ y - c[nz:], prob._row_residuals(y)[1], atol=1e-12)


def test_push_with_stalled_violation_stops_early():
    """A push no plan can absorb: the SQP stops when the violation no longer drops (instead of
    spending sqp_iterations_max QPs on a minimum-violation plan)."""
    planner = ComPlanner()
    p_rest = np.array([*centroid(QUAD.vertices), H_NOM])
    base = planner.solve(0.0, p_rest, np.zeros(3), np.zeros(3), [(0, 5, QUAD)], (0, 0), H_NOM)
    p, v, a = base.evaluate(0.3)
    plan = planner.solve(0.3, p, v + np.array([2.5, 0.0, 0.0]), a, [(0, 5, QUAD)], (0, 0), H_NOM)
    assert plan.ok and plan.softened and not plan.feasible
    h = plan.violation_history
    assert plan.iterations < ComPlannerParams().sqp_iterations_max
    assert len(h) == 1 or h[-1] > ComPlannerParams().sqp_stall_ratio * h[-2]


def test_static_walk_triangles():
    v = (0.1, 0.0)
    ph = gait_phases("static_walk", 0.0, v)
    p0, v0, a0 = start_state(ph, v)
    plan = ComPlanner().solve(0.0, p0, v0, a0, ph, v, H_NOM)
    assert plan.ok and plan.feasible, plan.message
    assert "triangle" in {s.polygon.kind for s in plan.segments}
    assert_zmp_inside_dense(plan, tol=1e-3)


def test_daqp_and_quadprog_agree():
    v = (0.4, 0.05)
    ph = gait_phases("trot", 0.0, v)
    plans = [
        ComPlanner(ComPlannerParams(solver=s)).solve(0.0, *start_state(ph, v), ph, v, H_NOM)
        for s in ("quadprog", "daqp")
    ]
    assert all(p.ok and p.feasible for p in plans)
    ts = dense_times(plans[0], 200)
    assert np.abs(plans[0].position(ts) - plans[1].position(ts)).max() < 1e-6


def test_velocity_command_may_be_a_function_of_time():
    box = support_polygon([(-5, -5), (5, -5), (5, 5), (-5, 5)], MARGIN)  # ZMP never binding
    v_des = lambda t: 0.4 * np.array([math.cos(0.8 * t), math.sin(0.8 * t)])  # noqa: E731
    P = ComPlannerParams(w_centroid=0.0)
    plan = ComPlanner(P).solve(
        0.0, [0, 0, H_NOM], [0.4, 0, 0], np.zeros(3), [(0.0, 2.0, box)], v_des, H_NOM
    )
    ts = np.linspace(0.0, 1.0, 21)
    assert np.abs(plan.velocity(ts)[:, :2] - np.array([v_des(t) for t in ts])).max() < 0.02


# -- flight ------------------------------------------------------------------------------------
@pytest.mark.parametrize("gait,v", [("running_trot", (0.5, 0.0)), ("pronk", (0.3, 0.0))])
def test_flight_phases_are_ballistic(gait, v):
    ph = gait_phases(gait, 0.0, v)
    p0, v0, a0 = start_state(ph, v)
    plan = ComPlanner().solve(0.0, p0, v0, a0, ph, v, H_NOM)
    assert plan.ok and plan.feasible, plan.message
    assert_starts_at(plan, p0, v0, a0)
    assert_c2(plan)
    flights = [s for s in plan.segments if s.is_flight]
    assert len(flights) >= 2
    for s in flights:
        ts = np.linspace(s.t_start, s.t_end, 50)
        a = plan.acceleration(ts)
        assert np.abs(a[:, :2]).max() < 1e-9 and np.abs(a[:, 2] + G).max() < 1e-9
        assert np.allclose(plan.zmp(ts[1:-1]), plan.position(ts[1:-1])[:, :2])  # no ZMP
    z = np.array([plan.position(t)[2] for t, _ in sample_points(plan)])  # band: in stance
    assert z.min() > H_NOM - 0.15 - 1e-6 and z.max() < H_NOM + 0.15 + 1e-6
    assert_zmp_inside_dense(plan, tol=5e-3)


def test_replanning_in_flight_starts_ballistic():
    phases = [(0.0, 0.12, None), (0.12, 0.48, QUAD), (0.48, 0.72, None), (0.72, 1.4, QUAD)]
    p0, v0 = np.array([0.0, 0.0, 0.45]), np.array([0.1, 0.0, 0.4])
    plan = ComPlanner().solve(0.0, p0, v0, np.array([0.3, 0.0, 1.0]), phases, (0.1, 0), H_NOM)
    assert plan.ok and plan.feasible, plan.message
    ts = np.linspace(0.0, 0.12, 13)
    expect = p0 + ts[:, None] * v0 + 0.5 * ts[:, None] ** 2 * np.array([0.0, 0.0, -G])
    assert np.abs(plan.position(ts) - expect).max() < 1e-12
    assert np.array_equal(plan.acceleration(0.0), [0.0, 0.0, -G])  # measured a replaced


def test_fixed_height_rejects_flight():
    with pytest.raises(ValueError):
        ComPlanner(ComPlannerParams(height_mode="fixed")).solve(
            0.0,
            [0, 0, H_NOM],
            np.zeros(3),
            np.zeros(3),
            [(0, 0.3, QUAD), (0.3, 0.5, None)],
            (0, 0),
            H_NOM,
        )


# -- linear vs nonlinear -----------------------------------------------------------------------
def test_constant_height_is_one_exact_qp():
    v = (0.5, 0.0)
    ph = gait_phases("trot", 0.0, v)
    P = ComPlannerParams(height_mode="fixed")
    p0, v0, a0 = start_state(ph, v)
    plan = ComPlanner(P).solve(0.0, p0, v0, a0, ph, v, H_NOM)
    assert plan.ok and plan.feasible and plan.iterations == 1
    ts = dense_times(plan)
    assert np.abs(plan.position(ts)[:, 2] - H_NOM).max() < 1e-12
    assert plan.max_zmp_violation < 1e-9  # exact ZMP (no linearisation error)
    # the QP does not depend on the linearisation point: it is the linear problem itself
    prob = ComProblem(P, 0.0, [p0, v0, a0], build_segments(0.0, ph, P), v, H_NOM, 0.0)
    assert not prob.nonlinear
    rng = np.random.default_rng(0)
    sols = [prob.solve_qp_at(y)[0] for y in (prob.cold_start(), rng.normal(size=prob.ny))]
    assert np.abs(sols[0] - sols[1]).max() < 1e-8
    assert np.abs(prob.spline(sols[0]).evaluate(ts) - plan.position(ts)).max() < 1e-8
    # warm-started from an unrelated previous plan: same answer
    planner = ComPlanner(P)
    planner.solve(0.0, p0 + 0.05, v0, a0, ph, (0.0, 0.2), H_NOM)
    again = planner.solve(0.0, p0, v0, a0, ph, v, H_NOM)
    assert np.abs(again.position(ts) - plan.position(ts)).max() < 1e-8


def test_sqp_converges_when_height_varies():
    v = (0.5, 0.0)
    ph = gait_phases("running_trot", 0.0, v)
    p0, v0, a0 = start_state(ph, v)
    plan = ComPlanner(ComPlannerParams(sqp_iterations_max=10)).solve(0.0, p0, v0, a0, ph, v, H_NOM)
    h = plan.violation_history
    assert plan.ok and plan.feasible and len(h) >= 3
    assert h[0] > 1e-3  # the first linearisation (constant height) is visibly wrong ...
    assert all(b <= a + 1e-12 for a, b in zip(h, h[1:]))  # ... and the SQP fixes it
    assert h[-1] < 1e-8
    z = plan.position(dense_times(plan))[:, 2]
    assert z.max() - z.min() > 0.05  # the height really varies
    # free height from rest at the nominal height reproduces the fixed-height plan when
    # nothing pushes z away from it (standing)
    p_rest = np.array([*centroid(QUAD.vertices), H_NOM])
    args = (0.0, p_rest, np.zeros(3), np.zeros(3), [(0.0, 2.0, QUAD)], (0, 0), H_NOM)
    free, fixed = (
        ComPlanner(ComPlannerParams(height_mode=m)).solve(*args) for m in ("free", "fixed")
    )
    ts = dense_times(free)
    assert np.abs(free.position(ts) - fixed.position(ts)).max() < 1e-7


# -- pushes ------------------------------------------------------------------------------------
@settings(max_examples=15, deadline=None)
@given(st.floats(0.0, 2 * math.pi), st.floats(0.0, 2.5))
def test_push_recovery_replans_from_the_measured_state(angle, speed):
    planner = ComPlanner()
    p_rest = np.array([*centroid(QUAD.vertices), H_NOM])
    base = planner.solve(0.0, p_rest, np.zeros(3), np.zeros(3), [(0, 5, QUAD)], (0, 0), H_NOM)
    t = 0.3
    p, v, a = base.evaluate(t)
    v = v + speed * np.array([math.cos(angle), math.sin(angle), 0.0])  # push: velocity jump
    plan = planner.solve(t, p, v, a, [(0, 5, QUAD)], (0, 0), H_NOM)
    assert plan.ok and not plan.fallback
    assert_starts_at(plan, p, v, a)
    ts = dense_times(plan)
    assert np.all(np.isfinite(plan.position(ts))) and np.all(np.isfinite(plan.zmp(ts)))
    if plan.feasible:
        assert_zmp_inside_dense(plan)
    else:  # not recoverable by the COM alone: minimum-violation plan, flagged
        assert plan.softened and "minimum-violation" in plan.message
        assert max(plan.max_zmp_violation, plan.max_bound_violation) > 1e-4
    if speed <= 0.4:
        assert plan.feasible
        assert np.linalg.norm(plan.velocity(plan.end_time)) < 0.1  # stopped again
    if speed >= 2.0:
        assert not plan.feasible


# -- failures ----------------------------------------------------------------------------------
def test_solver_failure_returns_finite_fallback(monkeypatch):
    p0 = np.array([0.02, -0.01, H_NOM])
    args = ([0.0, 0.0, 0.0], np.zeros(3), [(0, 5, QUAD)], (0, 0), H_NOM)
    monkeypatch.setattr(com_problem, "solve_qp", lambda *a, **k: (None, "forced failure"))
    planner = ComPlanner()
    plan = planner.solve(0.0, p0, *args)
    assert not plan.ok and plan.fallback and "forced failure" in plan.message
    ts = np.linspace(-1.0, 3.0, 50)
    assert np.allclose(plan.position(ts), p0) and np.all(plan.velocity(ts) == 0.0)
    monkeypatch.undo()
    good = planner.solve(0.0, p0, *args)
    assert good.ok
    monkeypatch.setattr(com_problem, "solve_qp", lambda *a, **k: (None, "forced failure"))
    plan = planner.solve(0.5, good.position(0.5), *args)
    assert not plan.ok and plan.fallback and "previous plan" in plan.message
    ts = np.linspace(0.5, 5.0, 50)  # the previous plan's tail, clamped beyond its end
    assert np.array_equal(plan.position(ts), good.position(ts))
    assert np.all(np.isfinite(plan.position(ts))) and np.all(np.isfinite(plan.zmp(ts)))


@pytest.mark.parametrize("solver", ["quadprog", "daqp"])
def test_bad_solver_answers_are_detected(monkeypatch, solver):
    mod = __import__(solver)
    name = "solve_qp" if solver == "quadprog" else "solve"

    def nan_answer(H, *args, **kwargs):
        return (
            (np.full(len(H), np.nan), 0.0, 1, {})
            if solver == "daqp"
            else (np.full(len(H), np.nan), 0.0)
        )

    for fake in (nan_answer, lambda *a, **k: (_ for _ in ()).throw(ValueError("inconsistent"))):
        monkeypatch.setattr(mod, name, fake)
        plan = ComPlanner(ComPlannerParams(solver=solver)).solve(
            0.0, [0, 0, H_NOM], np.zeros(3), np.zeros(3), [(0, 2, QUAD)], (0, 0), H_NOM
        )
        assert not plan.ok and plan.fallback
        assert np.all(np.isfinite(plan.position(np.linspace(0, 2, 9))))


def test_non_finite_input_raises():
    with pytest.raises(ValueError):
        ComPlanner().solve(
            0.0, [np.nan, 0, H_NOM], np.zeros(3), np.zeros(3), [(0, 2, QUAD)], (0, 0), H_NOM
        )


def test_plan_segment_flight_flag():
    assert PlanSegment(0, 1, None).is_flight and not PlanSegment(0, 1, QUAD).is_flight
