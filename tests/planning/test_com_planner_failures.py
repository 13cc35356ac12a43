"""The COM planner's failures: a failed or wrong QP answer gives a finite fallback (the
measured state held, or the previous plan's tail); bad input raises."""

from __future__ import annotations

import numpy as np
import pytest

import alma.planning.com_problem as com_problem
from alma.planning.com_planner import ComPlanner, ComPlannerParams, PlanSegment
from alma.planning.support_polygon import support_polygon

H_NOM = 0.5
MARGIN = 0.02
HIPS = {"LF": (0.35, 0.2), "RF": (0.35, -0.2), "LH": (-0.35, 0.2), "RH": (-0.35, -0.2)}
QUAD = support_polygon(list(HIPS.values()), MARGIN)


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
