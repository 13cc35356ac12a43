"""Foothold planner: one QP over the (x, y) footholds of the legs about to swing (plain numpy).

ALMA (Bellicoso et al., ICRA 2019, Sec. III-B) plans the footholds of the swing legs as in the
RA-L 2018 planner (inverted-pendulum reference + kinematic-reach constraints in a QP), but
referenced to the **whole-body COM** instead of the torso centre, since the arm shifts the COM.

Frames and units: world frame W (z up), metres, seconds, radians. The *base-yaw frame* Y is W
rotated by a yaw angle about z (roll/pitch ignored); ``R(psi)`` is the 2-D rotation. All inputs
and outputs are horizontal (x, y); the caller adds the terrain height.

For every planned leg ``i`` with time to touchdown ``t_i`` and stance duration ``T_i``:

* predicted yaw at touchdown ``psi_i = base_yaw + yaw_rate_des * t_i``;
* predicted horizontal displacement ``d_i = integral_0^t_i R(base_yaw + yaw_rate_des s) v_B ds``
  for a base-frame command ``v_B`` (a circular arc; ``v_W t_i`` for a world-frame command);
* nominal hip projection ``hip_i = com_xy + d_i + R(psi_i) hip_offset_B``: the hip offset of the
  base frame is placed **relative to the COM** (so a COM shifted by the arm shifts the footholds
  by the same amount) and rotated by the yaw at touchdown (so a yaw rate rotates the footholds
  about the COM);
* reference ``r_i = hip_i + v_W(psi_i) T_i / 2 + k (v_meas - v_W(base_yaw)) sqrt(h / g)``: the
  velocity feed-forward (``v_W(psi) = R(psi) v_B``, the command at heading psi) and the
  inverted-pendulum (capture-point) feedback, robot faster than commanded -> feet further ahead.
  With ``angular_feedforward`` the hip's tangential velocity ``yaw_rate_des x hip_offset`` is
  added to the feed-forward (the foot then lands where the hip is at mid-stance when turning).

QP: ``min sum_i w_ref |p_i - r_i|^2 + w_prev |p_i - prev_i|^2`` (the second term only for legs in
``previous``) subject to ``p_i`` in the leg's reach region: a polygon (vertices relative to the
reach centre, in the yaw-at-touchdown frame Y(psi_i)), by default the box
``|x| <= reach_half_extent[0], |y| <= reach_half_extent[1]``. The reach centre is ``hip_i``, or,
if ``base_xy`` is given, the predicted *kinematic* hip ``base_xy + d_i + R(psi_i) hip_offset_B``
(the region then stays attached to the torso while the references follow the COM).

Solved with quadprog (Goldfarb-Idnani, as in the paper) or daqp. If the solver fails or returns
an infeasible point, the plan holds each reference projected onto its region (exact projection:
the cost is isotropic and separable per leg) with ``ok=False``. Non-finite inputs raise.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from alma.planning.support_polygon import hull_vertices, polygon_halfplanes

FEASIBILITY_TOL = 1e-7


@dataclass(frozen=True)
class FootholdParams:
    """Foothold QP parameters (lengths in m, gains dimensionless)."""

    reach_half_extent: tuple[float, float] = (0.15, 0.12)  # box half sizes in Y(psi_td) [m]
    reach_polygon: tuple | None = None  # (k, 2) convex region relative to the reach centre
    feedback_gain: float = 1.0  # k of the inverted-pendulum feedback
    weight_ref: float = 1.0  # weight of |p - r|^2 (> 0)
    weight_prev: float = 0.1  # weight of |p - previous|^2 (>= 0), smoothing between replans
    gravity: float = 9.81  # [m/s^2]
    angular_feedforward: bool = False  # add (yaw_rate x hip_offset) T/2 to the feed-forward
    solver: str = "quadprog"  # "quadprog" | "daqp"


@dataclass
class FootholdPlan:
    """Result of :func:`plan_footholds` (all points world-frame (x, y), np.ndarray (2,))."""

    footholds: dict[str, np.ndarray]
    references: dict[str, np.ndarray]
    ok: bool
    message: str
    reach_centers: dict[str, np.ndarray] = field(default_factory=dict)
    touchdown_yaw: dict[str, float] = field(default_factory=dict)
    constraint_active: dict[str, bool] = field(default_factory=dict)  # solution on the boundary


def rot2(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def arc_displacement(v_B, yaw: float, yaw_rate: float, t: float) -> np.ndarray:
    """World displacement after ``t`` s at constant base-frame velocity ``v_B`` and yaw rate."""
    v_B = np.asarray(v_B, dtype=float)
    wt = yaw_rate * t
    if abs(wt) < 1e-8:  # series of sin(wt)/w and (1 - cos(wt))/w
        a, b = t * (1.0 - wt * wt / 6.0), t * wt * 0.5
    else:
        a, b = math.sin(wt) / yaw_rate, (1.0 - math.cos(wt)) / yaw_rate
    return rot2(yaw) @ (np.array([[a, -b], [b, a]]) @ v_B)


def _vec2(x, name: str) -> np.ndarray:
    v = np.asarray(x, dtype=float).reshape(-1)
    if v.shape[0] < 2 or not np.all(np.isfinite(v[:2])):
        raise ValueError(f"{name} must be a finite (x, y), got {x!r}")
    return v[:2].copy()


def _scalar(x, name: str, lo: float = -math.inf) -> float:
    v = float(x)
    if not math.isfinite(v) or v < lo:
        raise ValueError(f"{name} must be finite and >= {lo}, got {x!r}")
    return v


def _region_halfplanes(params: FootholdParams, polygon=None) -> tuple[np.ndarray, np.ndarray]:
    """(G, h) of the reach region in the yaw frame, relative to the reach centre."""
    poly = polygon if polygon is not None else params.reach_polygon
    if poly is None:
        ex, ey = (float(e) for e in params.reach_half_extent)
        if not (ex >= 0.0 and ey >= 0.0):
            raise ValueError(f"reach_half_extent must be >= 0, got {params.reach_half_extent}")
        return (
            np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]),
            np.array([ex, ex, ey, ey]),
        )
    v = hull_vertices(np.asarray(poly, dtype=float))
    if len(v) < 3:
        raise ValueError("a reach polygon needs >= 3 non-collinear vertices")
    return polygon_halfplanes(v)


def project_onto_region(q, G: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Euclidean projection of ``q`` onto the convex polygon (or box) ``{p : G p <= h}``.

    Small closed form used by the fallback: the point itself if inside, else the nearest of the
    projections onto the (clipped) edge lines and the vertices that are feasible.
    """
    q = np.asarray(q, dtype=float)
    if np.all(G @ q <= h + FEASIBILITY_TOL):
        return q.copy()
    cands = []
    for i in range(len(G)):  # foot of the perpendicular on each edge line
        cands.append(q - (G[i] @ q - h[i]) * G[i])
    for i in range(len(G)):  # pairwise intersections (vertices)
        for j in range(i + 1, len(G)):
            A = np.vstack([G[i], G[j]])
            if abs(np.linalg.det(A)) > 1e-12:
                cands.append(np.linalg.solve(A, h[[i, j]]))
    feas = [c for c in cands if np.all(G @ c <= h + 1e-9)]
    return min(feas, key=lambda c: float(np.sum((c - q) ** 2)))


def _solve_qp(
    H_diag: np.ndarray, f: np.ndarray, A: np.ndarray, b: np.ndarray, solver: str
) -> tuple[np.ndarray | None, str]:
    """min 1/2 x' diag(H) x + f' x s.t. A x <= b. Returns (x or None, message)."""
    if solver == "quadprog":
        import quadprog

        try:
            x = quadprog.solve_qp(np.diag(H_diag), -f, -A.T, -b, 0)[0]
        except ValueError as exc:  # "constraints are inconsistent" / "matrix G not PD"
            return None, f"quadprog failed: {exc}"
        return np.asarray(x, dtype=float), "quadprog: optimal"
    if solver == "daqp":
        import daqp

        x, _, flag, _ = daqp.solve(
            np.diag(H_diag),
            f,
            np.ascontiguousarray(A),
            b,
            np.full(len(b), -1e30),
            np.zeros(len(b), dtype=np.int32),
            primal_tol=1e-9,
        )  # default 1e-6 > FEASIBILITY_TOL
        if flag < 1:
            return None, f"daqp failed: exitflag {flag}"
        return np.asarray(x, dtype=float), "daqp: optimal"
    raise ValueError(f"unknown solver {solver!r} (quadprog | daqp)")


def plan_footholds(
    legs: Sequence[str],
    hip_offsets_B: Mapping[str, Sequence[float]],
    com_xy,
    com_vel_xy,
    com_height: float,
    base_yaw: float,
    v_des_xy,
    yaw_rate_des: float,
    time_to_touchdown: Mapping[str, float],
    stance_duration: Mapping[str, float],
    previous: Mapping[str, Sequence[float]] | None = None,
    params: FootholdParams | None = None,
    *,
    velocity_frame: str = "base",
    base_xy=None,
    reach_polygons: Mapping[str, Sequence] | None = None,
) -> FootholdPlan:
    """Plan the (x, y) footholds of ``legs`` (module docstring: frames, reference, QP).

    ``hip_offsets_B``: hip (x, y) relative to the base origin, base frame. ``com_xy`` /
    ``com_vel_xy``: measured whole-body COM position / velocity, world. ``com_height``: COM
    height above the ground [m]. ``v_des_xy``: commanded velocity, base-yaw frame if
    ``velocity_frame == "base"`` (default), world frame if ``"world"``. ``yaw_rate_des`` [rad/s].
    ``time_to_touchdown`` / ``stance_duration``: per leg [s], finite, >= 0 (the stance that
    follows the touchdown). ``previous``: last planned footholds (world), only legs present are
    smoothed. ``base_xy``: base position (world), centres the reach regions on the kinematic
    hips instead of the COM-referenced ones. ``reach_polygons``: per-leg override of the region.
    """
    params = params or FootholdParams()
    legs = tuple(legs)
    if len(set(legs)) != len(legs):
        raise ValueError(f"legs must be unique, got {legs}")
    if velocity_frame not in ("base", "world"):
        raise ValueError("velocity_frame must be 'base' or 'world'")
    if not params.weight_ref > 0.0 or not params.weight_prev >= 0.0:
        raise ValueError("weight_ref must be > 0 and weight_prev >= 0")
    com = _vec2(com_xy, "com_xy")
    v_meas = _vec2(com_vel_xy, "com_vel_xy")
    v_cmd = _vec2(v_des_xy, "v_des_xy")
    h = _scalar(com_height, "com_height", 0.0)
    yaw = _scalar(base_yaw, "base_yaw")
    wz = _scalar(yaw_rate_des, "yaw_rate_des")
    g = _scalar(params.gravity, "gravity", 1e-9)
    base = None if base_xy is None else _vec2(base_xy, "base_xy")
    v_now_W = rot2(yaw) @ v_cmd if velocity_frame == "base" else v_cmd
    feedback = params.feedback_gain * (v_meas - v_now_W) * math.sqrt(h / g)

    refs, centers, yaws, regions = {}, {}, {}, {}
    for leg in legs:
        t_td = _scalar(time_to_touchdown[leg], f"time_to_touchdown[{leg}]", 0.0)
        t_st = _scalar(stance_duration[leg], f"stance_duration[{leg}]", 0.0)
        hip_B = _vec2(hip_offsets_B[leg], f"hip_offsets_B[{leg}]")
        psi = yaw + wz * t_td
        R = rot2(psi)
        if velocity_frame == "base":
            disp, v_td_W = arc_displacement(v_cmd, yaw, wz, t_td), R @ v_cmd
        else:
            disp, v_td_W = v_cmd * t_td, v_cmd
        if params.angular_feedforward:
            v_td_W = v_td_W + R @ (wz * np.array([-hip_B[1], hip_B[0]]))
        hip_W = R @ hip_B
        refs[leg] = com + disp + hip_W + v_td_W * (0.5 * t_st) + feedback
        centers[leg] = (com if base is None else base) + disp + hip_W
        yaws[leg] = psi
        poly = None if reach_polygons is None else reach_polygons.get(leg)
        G_Y, h_Y = _region_halfplanes(params, poly)
        G_W = G_Y @ R.T  # G_Y R^T (p - c) <= h_Y
        regions[leg] = (G_W, h_Y + G_W @ centers[leg])

    n = len(legs)
    H_diag, f = np.zeros(2 * n), np.zeros(2 * n)
    A_blocks, b_blocks = [], []
    for i, leg in enumerate(legs):
        w, target = params.weight_ref, params.weight_ref * refs[leg]
        if previous is not None and leg in previous and params.weight_prev > 0.0:
            w += params.weight_prev
            target = target + params.weight_prev * _vec2(previous[leg], f"previous[{leg}]")
        H_diag[2 * i : 2 * i + 2] = 2.0 * w
        f[2 * i : 2 * i + 2] = -2.0 * target
        G_W, hw = regions[leg]
        blk = np.zeros((len(G_W), 2 * n))
        blk[:, 2 * i : 2 * i + 2] = G_W
        A_blocks.append(blk)
        b_blocks.append(hw)

    def fallback(msg: str) -> FootholdPlan:
        feet = {leg: project_onto_region(refs[leg], *regions[leg]) for leg in legs}
        return _plan(feet, False, msg + "; returned the references projected onto the regions")

    def _plan(feet, ok, msg) -> FootholdPlan:
        active = {
            leg: bool(np.max(regions[leg][0] @ feet[leg] - regions[leg][1]) > -1e-6) for leg in legs
        }
        return FootholdPlan(feet, refs, ok, msg, centers, yaws, active)

    if n == 0:
        return _plan({}, True, "no legs to plan")
    A, b = np.vstack(A_blocks), np.concatenate(b_blocks)
    x, msg = _solve_qp(H_diag, f, A, b, params.solver)
    if x is None:
        return fallback(msg)
    if not np.all(np.isfinite(x)) or np.max(A @ x - b) > FEASIBILITY_TOL:
        return fallback(f"{msg} but the solution violates the reach constraints")
    return _plan({leg: x[2 * i : 2 * i + 2].copy() for i, leg in enumerate(legs)}, True, msg)


def reach_violation(
    plan: FootholdPlan,
    params: FootholdParams | None = None,
    reach_polygons: Mapping[str, Sequence] | None = None,
) -> dict[str, float]:
    """Per leg ``max(G (p - c) - h)`` in the yaw-at-touchdown frame (<= 0: inside the region)."""
    params = params or FootholdParams()
    out = {}
    for leg, p in plan.footholds.items():
        poly = None if reach_polygons is None else reach_polygons.get(leg)
        G_Y, h_Y = _region_halfplanes(params, poly)
        q = rot2(plan.touchdown_yaw[leg]).T @ (p - plan.reach_centers[leg])
        out[leg] = float(np.max(G_Y @ q - h_Y))
    return out
