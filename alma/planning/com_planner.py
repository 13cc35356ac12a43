"""Receding-horizon ZMP-constrained COM planner (Bellicoso et al., RA-L 2018 / ALMA ICRA 2019).

Plain numpy + a dense QP solver (quadprog = Goldfarb-Idnani as in the paper, or daqp).

Model: point-mass COM ``p`` over flat ground at height ``ground_height`` (heights below are above
the ground). ZMP ``p_zmp = p_xy - p_z / (z'' + g) p''_xy``. Multiplying ``G p_zmp <= h`` by the
normal acceleration ``F = z'' + g >= 0`` gives the bilinear, singularity-free form used here::

    f(p, p'') = F (G p_xy - h) - p_z G p''_xy <= 0,   F >= 0   (unilateral contact)

(at lift-off F -> 0 and p''_xy -> 0 continuously, so no division ever happens).

Trajectory: one quintic per axis per *segment*; segments are the support phases in
``[t_now, t_now + horizon]``, phases longer than ``max_segment_duration`` split evenly. The
decision variables are the COM states (p, v, a) at the knots (segment boundaries); a segment is the
quintic Hermite interpolant of its two knot states (:mod:`alma.planning.com_spline`), so the
spline is C2 by construction and knot 0 *is* the measured state (p, v, a): the plan starts exactly
there and re-planning from the measured state is what makes the robot recover from pushes.
Flight segments (polygon kind 'none') have no variables of their own: their end knot is the
ballistic propagation of their start knot (p += v T + a_b T^2/2, v += a_b T, a = a_b with
a_b = (0, 0, -g)) and both knots' accelerations are fixed to a_b, so the quintic degenerates to the
exact parabola (z'' = -g, x'' = y'' = 0 throughout). If the first segment is flight, the measured
acceleration is replaced by a_b. ``height_mode="fixed"`` prescribes z (a quintic from the measured
z state to ``height_nominal`` over ``height_transition_time``, then constant): the ZMP constraint is
then linear in the x-y variables and a single QP gives the exact solution (no flight allowed).

Cost (exact Gauss-Legendre quadrature per segment)::

    integral w_acc |p''|^2 + w_acc_z z''^2 + w_vel |p'_xy - v_des(t)|^2 + w_height (p_z - h_nom)^2
             + w_centroid |p_xy - c_k|^2 dt  +  w_reg |y|^2

``c_k`` is the centroid of the segment's support polygon (no term in flight); ``y`` are the
variables with positions relative to the measured COM (x, y) and the ground (z). The explicit
regulariser keeps the QP Hessian strictly positive definite (quadprog needs it); the QP is solved
in Jacobi-scaled variables (unit Hessian diagonal).

Constraints (all rows in metres) at ``samples_per_phase`` equally spaced samples per stance
segment, more if needed to keep them ``max_sample_spacing`` apart (end points included, so a
phase boundary lies in both polygons): ``f_r / g <= 0`` for every half-plane r of the polygon;
contact force ``min_normal_acceleration <= F / g <= max_normal_acceleration`` (the minimum is 0 in
stance segments next to a flight segment, where F must reach 0 at lift-off / touchdown); height
``|p_z - h_nom| <= height_band``; and (``terminal_dcm``) capturability at the end of the last
stance segment: the DCM ``p_xy + v_xy / sqrt(g / h_nom)`` inside the hull of the stance vertices
of the last ``terminal_window`` seconds (a ZMP-feasible *fall* is thus infeasible, hence flagged).
Point / line / area supports are handled alike through the half-planes of
:func:`alma.planning.support_polygon.support_polygon` (2..4 feet in general position through
its faster equivalent :func:`alma.planning.com_geometry.fast_support_polygon`). Rows that do not
depend on the variables (the sample at t_now, fixed by the measured p, v, a) are left out of the
QP and reported as ``initial_violation``. The QP is solved with hard constraints; if that fails
(e.g. a large push) it is re-solved with one slack per sample (``row <= s_j``, cost
``slack_weight s_j^2``): the minimum-violation plan, returned with ``softened=True``,
``feasible=False``.

SQP: ``f`` is bilinear in (p_z, p''_z) x (p_xy, p''_xy); each iteration linearises it at the
current iterate (first-order Taylor, exact where z is fixed) and solves the QP; iterations after
the first use a backtracking line search on the merit function (cost + ``merit_weight`` L1 +
``slack_weight`` L2 of the exact per-sample violations). The linearisation point of a new solve
is the previous plan evaluated at the new knots (warm start), else a cold guess. A warm-started
solve runs ``sqp_iterations`` (default 1: a real-time iteration, the receding horizon carries the
convergence over to the next re-plan) and continues, up to ``sqp_iterations_max``, while the
violation exceeds ``feasibility_tol`` (e.g. after a push); a cold start runs up to
``sqp_iterations_max``; any solve stops early when the step is below ``step_tol``, no descent is
found, or the violation stays above ``feasibility_tol`` while dropping by less than
``1 - sqp_stall_ratio`` (a minimum-violation plan is not refined forever). Failure (exception,
status, non-finite or constraint-violating QP answer) of the first QP returns the previous plan
(its tail, absolute times; clamped beyond its end) or, without one, a constant-state plan at the
measured position, with ``ok=False``; a later failure keeps the last good iterate.

Cost per re-plan (``alma bench planner``): the transcription is condensed per axis and everything
fixed by the segment durations (sample / quadrature maps, Hessian, scaling) is a
:class:`alma.planning.com_structure.ComStructure`, cached (LRU, ``structure_cache`` entries) by the
rounded durations: in a periodic gait re-planned at a fixed rate the durations repeat every cycle,
so a re-plan is mostly the state-dependent offsets, the ZMP rows and one QP.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from alma.planning.append_log import clone
from alma.planning.com_geometry import fast_support_polygon
from alma.planning.com_problem import ComProblem
from alma.planning.com_spline import QuinticSpline
from alma.planning.com_structure import ComStructure, structure_key
from alma.planning.support_polygon import SupportPolygon


@dataclass(frozen=True)
class ComPlannerParams:
    horizon: float = 1.2  # [s]
    samples_per_phase: int = 6  # ZMP constraint samples per (stance) segment, >= 2 ...
    max_sample_spacing: float = 0.04  # [s] ... or more, so that samples are at most this apart
    zmp_margin: float = 0.02  # [m] used when a phase gives contact points, not a SupportPolygon
    w_acc: float = 1e-3
    w_acc_z: float = 1e-2  # extra weight on z'' (vertical motion is costly; total w_acc + w_acc_z)
    w_vel: float = 1.0
    w_height: float = 10.0
    w_centroid: float = 3.0  # pull towards the support centroids (convergence when standing)
    w_reg: float = 1e-8
    slack_weight: float = 1e6  # [1/m^2] quadratic penalty of the slacks (infeasible QPs only)
    merit_weight: float = 1e3  # [1/m] L1 weight of the violation in the line-search merit
    sqp_iterations: int = 1  # per warm-started solve (1: real-time iteration) ...
    sqp_iterations_max: int = 8  # ... continued up to this while infeasible; cold starts
    sqp_stall_ratio: float = 0.9  # ... unless the violation dropped by less than 10 %
    step_tol: float = 1e-7  # stop when max |y_k+1 - y_k| is below (m, m/s, m/s^2)
    feasibility_tol: float = 1e-4  # [m] sample violation above which feasible=False
    min_normal_acceleration: float = 0.5  # (z'' + g) / g >= this (0 in phases next to flight)
    max_normal_acceleration: float = 3.0  # (z'' + g) / g <= this at the samples
    height_band: float = 0.15  # [m] |p_z - height_nominal| <= this at the samples
    terminal_dcm: bool = True  # capture point at the horizon end inside the recent footholds
    terminal_window: float = 0.6  # [s] stance vertices of this final window span that region
    max_segment_duration: float = 0.4  # [s] longer phases are split
    min_phase_duration: float = 5e-3  # [s] shorter phases are merged into a neighbour
    quadrature_points: int = 5  # Gauss-Legendre points per segment for the cost
    height_mode: str = "free"  # "free" (optimised z, SQP) | "fixed" (prescribed z, one QP)
    height_transition_time: float = 0.4  # [s] fixed mode: measured z -> nominal
    constrain_initial_acceleration: bool = True  # a(t_now) = com_a (else free)
    line_search: bool = True
    solver: str = "quadprog"  # "quadprog" | "daqp"
    structure_cache: int = 128  # structures kept (LRU) by segment durations, ~0.1 MB each at 1.2 s
    gravity: float = 9.81


@dataclass(frozen=True)
class PlanSegment:
    t_start: float
    t_end: float
    polygon: SupportPolygon | None  # None: flight

    @property
    def is_flight(self) -> bool:
        return self.polygon is None or self.polygon.is_empty


@dataclass
class ComPlan:
    """A COM plan: evaluation at any t (clamped to [start_time, end_time]) and diagnostics."""

    spline: QuinticSpline
    segments: tuple[PlanSegment, ...]
    gravity: float
    ok: bool
    feasible: bool
    fallback: bool
    message: str
    softened: bool = False  # some QP needed the slacks (constraints could not be met)
    solve_time: float = 0.0  # [s] wall time of solve()
    qp_time: float = 0.0  # [s] of which in the QP solver
    iterations: int = 0  # QPs solved successfully
    max_zmp_violation: float = math.inf  # [m] max_j max_r f_r / g at the samples (>= 0)
    max_bound_violation: float = math.inf  # [m] unilateral / max force / height rows
    initial_violation: float = math.inf  # [m] at t_now (fixed by the measured state)
    violation_history: list[float] = field(default_factory=list)  # after each iteration
    sample_times: np.ndarray = field(default_factory=lambda: np.zeros(0))  # constraint samples
    qp_messages: list[str] = field(default_factory=list)

    start_time = property(lambda self: self.spline.start_time)
    end_time = property(lambda self: self.spline.end_time)

    def position(self, t):
        return self.spline.evaluate(t, 0)

    def velocity(self, t):
        return self.spline.evaluate(t, 1)

    def acceleration(self, t):
        return self.spline.evaluate(t, 2)

    def evaluate(self, t):
        """(p, v, a), each (3,) for a scalar t or (N, 3)."""
        if np.ndim(t) == 0:
            return self.spline.evaluate_all(t)
        return self.position(t), self.velocity(t), self.acceleration(t)

    def zmp(self, t):
        """ZMP (x, y) of the point-mass model; the COM (x, y) where z'' + g <= 1e-9 g (flight)."""
        p, a = np.atleast_2d(self.position(t)), np.atleast_2d(self.acceleration(t))
        F = a[:, 2] + self.gravity
        ok = F > 1e-9 * self.gravity
        out = p[:, :2].copy()
        out[ok] -= (p[ok, 2] / F[ok])[:, None] * a[ok, :2]
        return out[0] if np.ndim(t) == 0 else out

    def polygon_at(self, t) -> SupportPolygon | None:
        """Support polygon of the segment holding t (right-continuous), None in flight."""
        return self.segments[int(self.spline.segment_index(t)[0])].polygon

    def zmp_violation(self, t):
        """Force-weighted violation max_r f_r / g (m, <= 0 inside) at t; -inf in flight."""
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        p, a = np.atleast_2d(self.position(ts)), np.atleast_2d(self.acceleration(ts))
        out = np.full(len(ts), -np.inf)
        idx = self.spline.segment_index(ts)
        for k in np.unique(idx):
            poly, i = self.segments[k].polygon, idx == k
            if poly is not None and not poly.is_empty:
                F = a[i, 2:3] + self.gravity
                f = F * (p[i, :2] @ poly.G.T - poly.h) - p[i, 2:3] * (a[i, :2] @ poly.G.T)
                out[i] = np.max(f, axis=1) / self.gravity
        return out[0] if np.ndim(t) == 0 else out

    def to_piecewise_polynomial(self):
        """Drake ``PiecewisePolynomial`` (3 x 1) of the COM position (not clamped outside)."""
        return self.spline.to_piecewise_polynomial()


def constant_plan(t0: float, t1: float, p, gravity: float, message: str) -> ComPlan:
    """Safe plan holding position ``p`` (v = a = 0) over [t0, t1] with ok=False."""
    c = np.zeros((1, 3, 6))
    c[0, :, 0] = np.asarray(p, dtype=float)
    seg = (PlanSegment(t0, t1, None),)
    return ComPlan(
        QuinticSpline([t0, max(t1, t0 + 1e-3)], c), seg, gravity, False, False, True, message
    )


def _as_polygon(poly, margin: float) -> SupportPolygon | None:
    if poly is None or isinstance(poly, SupportPolygon):
        return None if poly is None or poly.is_empty else poly
    if isinstance(poly, str):
        raise TypeError("phases need geometry: a SupportPolygon, contact points or None")
    if len(poly) == 0:
        return None
    sp = fast_support_polygon(poly, margin)
    return None if sp.is_empty else sp


def build_segments(t_now: float, phases, params: ComPlannerParams) -> list[PlanSegment]:
    """Clip the phases to [t_now, t_now + horizon], merge tiny ones, split long ones.

    ``phases``: sequence of (t_start, t_end, polygon) (or objects with those attributes), tiling
    the horizon in order; polygon a SupportPolygon, (N, 2|3) contact points or None (flight).
    The first phase is extended back to t_now; a phase shorter than ``min_phase_duration`` is
    absorbed by its predecessor (the first one by its successor). The plan ends at the horizon or
    at the end of the last phase, whichever is first.
    """
    t_end = t_now + params.horizon
    items = []
    for ph in phases:
        if hasattr(ph, "t_start"):
            ts, te, poly = ph.t_start, ph.t_end, ph.polygon
        else:
            ts, te, poly = ph
        if float(te) > t_now + params.min_phase_duration * 1e-3 and float(ts) < t_end:
            items.append(
                [max(float(ts), t_now), min(float(te), t_end), _as_polygon(poly, params.zmp_margin)]
            )
    if not items:
        raise ValueError("no support phase covers the planning horizon")
    items[0][0] = t_now
    for a, b in zip(items[:-1], items[1:]):
        b[0] = a[1]  # enforce tiling (the caller's phases should already tile)
    merged: list[list] = []
    for it in items:
        if it[1] - it[0] < params.min_phase_duration and merged:
            merged[-1][1] = it[1]
        elif merged and merged[-1][1] - merged[-1][0] < params.min_phase_duration:
            merged[-1][1:] = [it[1], it[2]]  # tiny first phase: taken over by its successor
        else:
            merged.append(list(it))
    if merged[-1][1] - merged[0][0] < params.min_phase_duration:
        raise ValueError("planning horizon shorter than min_phase_duration")
    out = []
    for ts, te, poly in merged:
        n = max(1, math.ceil((te - ts) / params.max_segment_duration - 1e-9))
        cuts = np.linspace(ts, te, n + 1)
        out.extend(PlanSegment(float(a), float(b), poly) for a, b in zip(cuts[:-1], cuts[1:]))
    return out


class ComPlanner:
    """Stateful receding-horizon COM planner (keeps the last plan for warm starts / fallback)."""

    def __init__(self, params: ComPlannerParams | None = None):
        self.params = params or ComPlannerParams()
        p = self.params
        if p.height_mode not in ("free", "fixed"):
            raise ValueError("height_mode must be 'free' or 'fixed'")
        if p.solver not in ("quadprog", "daqp"):
            raise ValueError(f"unknown solver {p.solver!r} (quadprog | daqp)")
        if (
            p.samples_per_phase < 2
            or p.quadrature_points < 3
            or p.horizon <= 0.0
            or p.max_sample_spacing <= 0.0
        ):
            raise ValueError(
                "need samples_per_phase >= 2, quadrature_points >= 3, horizon > 0, "
                "max_sample_spacing > 0"
            )
        if (
            min(p.w_acc, p.w_acc_z, p.w_vel, p.w_height, p.w_centroid) < 0.0
            or p.w_reg <= 0.0
            or p.slack_weight <= 0.0
            or p.merit_weight < 0.0
        ):
            raise ValueError("weights must be >= 0 (w_reg, slack_weight > 0)")
        self.last_plan: ComPlan | None = None  # last successful (non-fallback) plan
        self._structures: OrderedDict[tuple, ComStructure] = OrderedDict()
        self.structure_hits = self.structure_misses = 0
        self.last_problem_size = (0, 0)  # (variables, constraint rows) of the last solve

    def reset(self) -> None:
        self.last_plan = None

    def __deepcopy__(self, memo):
        """A copy sharing the structure cache (a memo of pure functions of the segment
        durations) and the last plan (replaced by a solve, never mutated)."""
        return clone(self)

    def _structure(self, segments) -> ComStructure:
        """The :class:`ComStructure` of these segment durations / flight flags (LRU cache)."""
        T = [s.t_end - s.t_start for s in segments]
        flight = [s.is_flight for s in segments]
        key = structure_key(T, flight)
        st = self._structures.get(key)
        if st is None:
            self.structure_misses += 1
            st = ComStructure(self.params, T, flight, self.params.height_mode == "fixed")
            if self.params.structure_cache > 0:
                self._structures[key] = st
                if len(self._structures) > self.params.structure_cache:
                    self._structures.popitem(last=False)
        else:
            self.structure_hits += 1
            self._structures.move_to_end(key)
        return st

    def solve(
        self,
        t_now: float,
        com_p,
        com_v,
        com_a,
        phases: Sequence,
        v_des_xy: Sequence[float] | Callable[[float], Sequence[float]],
        height_nominal: float,
        *,
        ground_height: float = 0.0,
        warm_start: bool = True,
    ) -> ComPlan:
        """Plan from the measured COM state at ``t_now`` (see the module docstring).

        ``com_p``/``com_v``/``com_a``: world-frame (3,) COM state (pass the previous plan's
        acceleration if the estimate is noisy). ``phases``: see :func:`build_segments`.
        ``v_des_xy``: world-frame (2,) velocity, or a callable t -> (2,) (e.g. rotating with the
        commanded yaw rate along the caller's path). ``height_nominal``: COM height above ground.
        """
        t0 = time.perf_counter()
        p = self.params
        state = [np.asarray(x, dtype=float).reshape(3) for x in (com_p, com_v, com_a)]
        if (
            not all(np.all(np.isfinite(x)) for x in state)
            or not math.isfinite(t_now)
            or not math.isfinite(height_nominal)
        ):
            raise ValueError("non-finite COM state, time or height")
        segments = build_segments(float(t_now), phases, p)
        if p.height_mode == "fixed" and any(s.is_flight for s in segments):
            raise ValueError("height_mode='fixed' cannot plan flight phases")
        prob = ComProblem(
            p,
            float(t_now),
            state,
            segments,
            v_des_xy,
            float(height_nominal) - ground_height,
            ground_height,
            self._structure(segments),
        )
        self.last_problem_size = (prob.ny, prob.n_rows)
        prev = self.last_plan if warm_start else None
        if not prob.nonlinear:  # one exact QP: the linearisation point does not matter
            y = np.zeros(prob.ny)
        else:
            y = prob.warm_start(prev) if prev is not None else prob.cold_start()
        n_iter = p.sqp_iterations if prev is not None else p.sqp_iterations_max
        y, iters, hist, msgs = prob.sqp(
            y,
            1 if not prob.nonlinear else n_iter,
            1 if not prob.nonlinear else p.sqp_iterations_max,
        )
        softened = iters > 0 and "softened" in msgs[iters - 1]  # the returned iterate
        if y is None:
            plan = self._fallback(float(t_now), state[0], "; ".join(msgs))
            plan.qp_messages, plan.solve_time = msgs, time.perf_counter() - t0
            return plan
        zmp_v, bound_v, init_v = prob.violations(y)
        feas = max(zmp_v, bound_v) <= p.feasibility_tol
        ok_msg = (
            "optimal"
            if feas and not softened
            else "constraints softened: minimum-violation plan"
            if softened
            else f"SQP not converged (violation {max(zmp_v, bound_v):.2e} m)"
        )
        if prob.nonlinear and len(msgs) > iters:
            ok_msg += f"; QP failed at iteration {iters + 1}: {msgs[-1]}"
        plan = ComPlan(
            prob.spline(y),
            tuple(segments),
            p.gravity,
            True,
            feas,
            False,
            ok_msg,
            softened=softened,
            iterations=iters,
            max_zmp_violation=zmp_v,
            max_bound_violation=bound_v,
            initial_violation=init_v,
            violation_history=hist,
            sample_times=prob.sample_times,
            qp_messages=msgs,
            qp_time=prob.qp_time,
        )
        plan.solve_time = time.perf_counter() - t0
        self.last_plan = plan
        return plan

    def _fallback(self, t_now: float, com_p: np.ndarray, why: str) -> ComPlan:
        prev = self.last_plan
        g = self.params.gravity
        if prev is not None and prev.end_time > t_now + 1e-6:
            return ComPlan(
                prev.spline,
                prev.segments,
                g,
                False,
                False,
                True,
                f"solver failed ({why}); previous plan (tail) returned",
            )
        return constant_plan(
            t_now,
            t_now + self.params.horizon,
            com_p,
            g,
            f"solver failed ({why}); constant-state plan returned",
        )
