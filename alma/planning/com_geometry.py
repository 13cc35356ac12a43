"""Fast support polygons for the COM planner's re-plans (plain Python floats + numpy).

:func:`alma.planning.support_polygon.support_polygon` is general (deduplication, SVD
collinearity test, Qhull, collinear-vertex removal, Chebyshev LP) and costs ~0.25 ms for a
quadrilateral, as much as the rest of a re-plan together. The COM planner builds one polygon per
support phase at every re-plan (50 Hz and at touchdowns), from 2..4 stance feet in *general
position* (distinct, not collinear, by centimetres). For those :func:`fast_support_polygon`
returns the same :class:`SupportPolygon` (same kind, vertices, half-planes ``G p <= h`` with the
margin, Chebyshev centre and radius; the CCW vertex order may start at another vertex) ~10x
faster; anything within ``GENERIC_SEPARATION`` of a degenerate configuration is handed to
``support_polygon`` itself, so tolerance decisions are never taken differently.
"""

from __future__ import annotations

import math

import numpy as np

from alma.planning.support_polygon import GEOM_TOL, SupportPolygon, _box, support_polygon

GENERIC_SEPARATION = 1e-4  # [m] >> GEOM_TOL: distances, widths and clearances of the fast path
_TRIPLES = {3: ((0, 1, 2),), 4: ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3))}


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def convex_hull(points, tol: float = 0.0) -> list:
    """CCW hull (Andrew's monotone chain) of 2-D points given as a list of (x, y).

    A vertex within ``tol`` of the line through its neighbours is dropped (``tol = 0``: only
    exactly collinear ones), which also merges points closer than ``tol``.
    """
    pts = sorted(points)
    if len(pts) <= 2:
        return pts
    out = []
    for seq in (pts, pts[::-1]):
        chain: list = []
        for p in seq:
            while len(chain) >= 2 and _cross(chain[-2], chain[-1], p) <= tol * math.dist(
                chain[-2], p
            ):
                chain.pop()
            chain.append(p)
        out.extend(chain[:-1])
    return out


def halfplanes_small(v: list) -> tuple[list, list]:
    """Unit outward normals and offsets of a CCW polygon given as a list of (x, y)."""
    G, h = [], []
    for (ax, ay), (bx, by) in zip(v, v[1:] + v[:1]):
        ln = math.hypot(bx - ax, by - ay)
        nx, ny = (by - ay) / ln, (ax - bx) / ln
        G.append((nx, ny))
        h.append(nx * ax + ny * ay)
    return G, h


def chebyshev_small(G: list, h: list) -> tuple[tuple, float] | None:
    """Largest disk ``G c + r <= h`` of a triangle / quadrilateral (unit rows): the best
    vertex of the LP (three active rows, Cramer's rule), as
    ``support_polygon.chebyshev_center`` enumerates them; None if degenerate."""
    best = None
    for i, j, k in _TRIPLES[len(h)]:
        (a1, a2), (b1, b2), (c1, c2) = G[i], G[j], G[k]
        hi, hj, hk = h[i], h[j], h[k]
        det = a1 * (b2 - c2) - a2 * (b1 - c1) + (b1 * c2 - b2 * c1)
        if abs(det) <= 1e-12:
            continue
        cx = (hi * (b2 - c2) - a2 * (hj - hk) + (hj * c2 - b2 * hk)) / det
        cy = (a1 * (hj - hk) - hi * (b1 - c1) + (b1 * hk - hj * c1)) / det
        r = (a1 * (b2 * hk - hj * c2) - a2 * (b1 * hk - hj * c1) + hi * (b1 * c2 - b2 * c1)) / det
        if (
            r >= 0.0
            and (best is None or r > best[2])
            and all(gx * cx + gy * cy + r <= hr + 1e-9 for (gx, gy), hr in zip(G, h))
        ):
            best = (cx, cy, r)
    return None if best is None else ((best[0], best[1]), best[2])


def _generic_hull(xy: list) -> list | None:
    """CCW hull of 3..4 points in general position (else None): points pairwise, hull
    vertices from their neighbours' line, other points from every edge line all further
    apart than GENERIC_SEPARATION."""
    sep = GENERIC_SEPARATION
    if any(math.dist(a, b) <= sep for i, a in enumerate(xy) for b in xy[i + 1 :]):
        return None
    hull = convex_hull(xy)
    k = len(hull)
    if k < 3:
        return None
    for i in range(k):
        a, b = hull[i], hull[(i + 1) % k]
        if _cross(hull[i - 1], b, a) / math.dist(hull[i - 1], b) >= -sep:  # vertex a
            return None
        ab = math.dist(a, b)
        if any(p is not a and p is not b and _cross(a, b, p) / ab <= sep for p in xy):
            return None
    return hull


def fast_support_polygon(points, margin: float) -> SupportPolygon:
    """``support_polygon(points, margin)`` for 2..4 contact points (see the module docstring)."""
    p = np.asarray(points, dtype=float)
    if (
        p.ndim != 2
        or not 2 <= len(p) <= 4
        or p.shape[1] < 2
        or margin < 0.0
        or not np.all(np.isfinite(p[:, :2]))
    ):
        return support_polygon(points, margin)
    xy = [(float(x), float(y)) for x, y in p[:, :2]]
    if len(xy) == 2:  # a line: hull_vertices keeps the input order
        (ax, ay), (bx, by) = xy
        length = math.hypot(bx - ax, by - ay)
        if length <= GENERIC_SEPARATION or (margin > 0.0 and length - 2.0 * margin < 1e-3):
            return support_polygon(points, margin)
        ux, uy = (bx - ax) / length, (by - ay) / length
        na, lt = -uy * ax + ux * ay, 1e-3  # n = (-uy, ux); support_polygon's line_tolerance
        G = np.array([(-uy, ux), (uy, -ux), (ux, uy), (-ux, -uy)])
        h = np.array([na + lt, -na + lt, ux * bx + uy * by - margin, -(ux * ax + uy * ay) - margin])
        return SupportPolygon(
            "line",
            np.array(xy),
            G,
            h,
            margin,
            False,
            np.array([0.5 * (ax + bx), 0.5 * (ay + by)]),
            0.0,
        )
    hull = _generic_hull(xy)
    if hull is None:
        return support_polygon(points, margin)
    G, h = halfplanes_small(hull)
    cheb = chebyshev_small(G, h)
    if cheb is None or (margin > 0.0 and abs(margin - cheb[1]) < GENERIC_SEPARATION):
        return support_polygon(points, margin)  # degenerate, or at the clipping decision
    c, r = np.array(cheb[0]), cheb[1]
    kind = "triangle" if len(hull) == 3 else "quadrilateral"
    if margin > 0.0 and margin > r - GEOM_TOL:
        Gb, hb = _box(c, min(1e-3, r / np.sqrt(2.0)))
        return SupportPolygon(kind, np.array(hull), Gb, hb, margin, True, c, r)
    return SupportPolygon(
        kind, np.array(hull), np.array(G), np.array(h) - margin, margin, False, c, r
    )


def hull_halfplanes(points) -> tuple[np.ndarray, np.ndarray]:
    """(G, h) of the unshrunk support of (N, 2) points: the hull edges if it has an area,
    else the line / point rows of ``support_polygon(points, 0)``."""
    xy = [(float(x), float(y)) for x, y in np.asarray(points, dtype=float)[:, :2]]
    hull = convex_hull(xy, GEOM_TOL)
    if len(hull) >= 3:
        G, h = halfplanes_small(hull)
        return np.array(G), np.array(h)
    sp = support_polygon(points, 0.0)
    return sp.G, sp.h
