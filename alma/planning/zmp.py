"""The ZMP side of the locomotion plan: the support phases handed to the COM planner (their
margins, `with_margins`) and the check of a plan's ZMP against them (`planned_zmp_violations`)."""

from __future__ import annotations

import numpy as np

from alma.planning.com_geometry import convex_hull, halfplanes_small
from alma.planning.support_polygon import support_polygon


def clearance(hull: list, q) -> float:
    """Signed distance of q inside the CCW polygon `hull` (> 0 inside): min over edges of h − G q."""
    G, h = halfplanes_small(hull)
    return min(hr - (gx * q[0] + gy * q[1]) for (gx, gy), hr in zip(G, h))


def planned_zmp_violations(plan, t_now: float, ground: float) -> np.ndarray:
    """Force-weighted ZMP violation [m] (<= 0 inside) of a COM plan at its constraint samples
    after t_now, against the polygon of every stance segment holding the sample (both segments at
    a boundary): ``max_r (F (G p_xy - h) - (p_z - ground) G p''_xy) / g`` with F = z'' + g, i.e.
    the ZMP's distance outside the polygon scaled by F / g (well defined as F -> 0 near flight).
    Heights are taken above ``ground`` (the plan's absolute z minus the ground height)."""
    ts = np.asarray(plan.sample_times, float)
    ts = ts[ts > t_now + 1e-9]
    out = []
    g = plan.gravity
    for seg in plan.segments:
        poly = seg.polygon
        if poly is None or poly.is_empty:
            continue  # flight: no support, no ZMP
        k = ts[(ts >= seg.t_start - 1e-9) & (ts <= seg.t_end + 1e-9)]
        if k.size == 0:
            continue
        p, a = np.atleast_2d(plan.position(k)), np.atleast_2d(plan.acceleration(k))
        F = a[:, 2:3] + g
        f = F * (p[:, :2] @ poly.G.T - poly.h) - (p[:, 2:3] - ground) * (a[:, :2] @ poly.G.T)
        out.append(np.max(f, axis=1) / g)
    return np.concatenate(out) if out else np.zeros(0)


def with_margins(phases: list, margin: float) -> list:
    """The phases for the COM planner, with the ZMP margin of an area support reduced where it
    would separate it from a neighbouring line support.

    At a phase boundary the ZMP (continuous: the COM spline is C2) must lie in both supports. A
    line support has no lateral margin, so an area support next to it must keep the line within
    its margin-eroded polygon: true for a trot (the diagonal crosses the middle of the 4-foot
    polygon), false for a pace, whose lateral lines are *edges* of the 4-foot polygon: with a
    margin every pace plan is infeasible. Such a polygon gets the largest margin (<= ``margin``)
    that still reaches the line, down to 0; other phases are passed on as contact points and get
    the planner's margin.
    """
    out = list(phases)
    for k, (t0, t1, pts) in enumerate(phases):
        if pts is None or len(pts) < 3:
            continue
        hull = convex_hull([(float(x), float(y)) for x, y in np.asarray(pts)[:, :2]])
        if len(hull) < 3:
            continue
        reach = margin
        for j in (k - 1, k + 1):
            if not 0 <= j < len(phases) or phases[j][2] is None or len(phases[j][2]) != 2:
                continue
            a, b = np.asarray(phases[j][2], float)[:, :2]
            ln = float(np.linalg.norm(b - a))
            if ln < 1e-9:
                continue
            u = (b - a) / ln
            s = min(margin, 0.5 * ln)  # the line's end caps are shrunk by the margin
            best = max(
                clearance(hull, a + u * (s + x * (ln - 2.0 * s))) for x in np.linspace(0.0, 1.0, 9)
            )
            reach = min(reach, max(best, 0.0))
        if reach < margin - 1e-12:
            out[k] = (t0, t1, support_polygon(np.asarray(pts), reach))
    return out
