"""Support polygons and their ZMP half-plane constraints ``G p <= h`` (plain numpy/scipy).

Given the horizontal (x, y) contact points of the stance feet, :func:`support_polygon` classifies
the support by the number of convex-hull vertices after merging duplicates and dropping
collinear points (tolerance ``tol``, metres):

* ``'none'``  (no contact, flight): no constraint, ``G`` has 0 rows, ``contains`` is always False.
* ``'point'`` (one distinct point c): the box ``|p - c|_inf <= point_tolerance``. A margin
  cannot be honoured, so ``margin > 0`` sets ``margin_clipped``.
* ``'line'``  (two distinct points, or all points collinear; segment a-b): a lateral band
  ``|n . (p - a)| <= line_tolerance`` (equality-ish, n the segment normal) plus two end caps
  shrunk by the margin along the segment, ``u . a + m <= u . p <= u . b - m``.
* ``'triangle'`` / ``'quadrilateral'`` / ``'polygon'`` (3 / 4 / >= 5 hull vertices): one row per
  edge with unit outward normal, every edge moved inwards by the margin m (exact erosion of the
  polygon by a disk of radius m).

If the margin empties the set (m >= inradius for an area, 2 m >= length for a segment), the set
collapses to a small box around the inner point (Chebyshev centre, resp. segment midpoint)
instead, and ``margin_clipped`` is True; an infeasible set is never returned.
All rows of ``G`` have unit norm, so ``G p - h`` is a signed distance-like violation in metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, QhullError

GEOM_TOL = 1e-6
KINDS = ("none", "point", "line", "triangle", "quadrilateral", "polygon")
_KIND_BY_COUNT = {0: "none", 1: "point", 2: "line", 3: "triangle", 4: "quadrilateral"}


def _as_points(points) -> np.ndarray:
    p = np.asarray(points, dtype=float)
    if p.size == 0:
        return np.zeros((0, 2))
    p = np.atleast_2d(p)
    if p.shape[1] < 2:
        raise ValueError(f"points must be (N, 2) (or (N, 3), z ignored), got {p.shape}")
    p = p[:, :2]
    if not np.all(np.isfinite(p)):
        raise ValueError("points must be finite")
    return p


def _dedup(p: np.ndarray, tol: float) -> np.ndarray:
    kept: list[np.ndarray] = []
    for q in p:
        if all(np.linalg.norm(q - k) > tol for k in kept):
            kept.append(q)
    return np.array(kept).reshape(-1, 2)


def _drop_collinear(v: np.ndarray, tol: float) -> np.ndarray:
    """Remove CCW polygon vertices lying within ``tol`` of the line through their neighbours."""
    v = list(v)
    changed = True
    while changed and len(v) > 3:
        changed = False
        for i in range(len(v)):
            a, b, c = v[i - 1], v[i], v[(i + 1) % len(v)]
            ac = c - a
            dist = abs(ac[0] * (b - a)[1] - ac[1] * (b - a)[0]) / max(np.linalg.norm(ac), 1e-300)
            if dist <= tol:
                del v[i]
                changed = True
                break
    return np.array(v)


def hull_vertices(points, tol: float = GEOM_TOL) -> np.ndarray:
    """Distinct convex-hull vertices (k, 2): CCW for k >= 3, segment end points for k == 2."""
    p = _dedup(_as_points(points), tol)
    if len(p) <= 2:
        return p
    mean = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - mean)
    u, n = vt[0], np.array([-vt[0][1], vt[0][0]])
    if np.max(np.abs((p - mean) @ n)) <= tol:  # collinear within tol -> extreme points
        s = (p - mean) @ u
        return np.array([p[np.argmin(s)], p[np.argmax(s)]])
    try:
        hull = ConvexHull(p)
    except QhullError:  # pragma: no cover - guarded by the collinearity test above
        s = (p - mean) @ u
        return np.array([p[np.argmin(s)], p[np.argmax(s)]])
    v = _drop_collinear(p[hull.vertices], tol)  # scipy: 2-D hull vertices are CCW
    return v


def classify(points, tol: float = GEOM_TOL) -> str:
    """'none' | 'point' | 'line' | 'triangle' | 'quadrilateral' | 'polygon'."""
    return _KIND_BY_COUNT.get(len(hull_vertices(points, tol)), "polygon")


def polygon_halfplanes(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(G, h) with unit outward normals for a CCW convex polygon (k >= 3 vertices)."""
    v = np.asarray(vertices, dtype=float)
    e = np.roll(v, -1, axis=0) - v
    n = np.column_stack([e[:, 1], -e[:, 0]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return n, np.einsum("ij,ij->i", n, v)


def centroid(vertices) -> np.ndarray:
    """Area centroid of a CCW polygon; midpoint of a segment; the point itself."""
    v = np.asarray(vertices, dtype=float).reshape(-1, 2)
    if len(v) == 0:
        raise ValueError("centroid of an empty support")
    if len(v) < 3:
        return v.mean(axis=0)
    x, y = v[:, 0], v[:, 1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    cross = x * y1 - x1 * y
    area = 0.5 * cross.sum()
    if abs(area) < 1e-300:
        return v.mean(axis=0)
    return np.array([((x + x1) * cross).sum(), ((y + y1) * cross).sum()]) / (6.0 * area)


def chebyshev_center(G: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre and radius of the largest disk inside {p : G p <= h} (rows of G unit norm).

    Small sets (<= 8 rows, i.e. any foot polygon) enumerate the vertices of the LP
    ``max r s.t. G c + r <= h`` (three active rows); larger ones call ``scipy.optimize.linprog``.
    """
    G = np.asarray(G, dtype=float)
    h = np.asarray(h, dtype=float)
    m = len(G)
    if 3 <= m <= 8:
        idx = np.array(list(combinations(range(m), 3)))
        a = np.concatenate([G[idx], np.ones(idx.shape + (1,))], axis=2)  # (K, 3, 3)
        ok = np.abs(np.linalg.det(a)) > 1e-12
        if np.any(ok):
            sol = np.linalg.solve(a[ok], h[idx[ok]][..., None])[..., 0]  # (K', 3): cx, cy, r
            feas = np.all(sol[:, :2] @ G.T + sol[:, 2:3] <= h + 1e-9, axis=1) & (sol[:, 2] >= 0)
            if np.any(feas):
                best = sol[feas][np.argmax(sol[feas][:, 2])]
                return best[:2].copy(), float(best[2])
    a_ub = np.column_stack([G, np.ones(m)])
    res = linprog(
        c=[0.0, 0.0, -1.0],
        A_ub=a_ub,
        b_ub=h,
        bounds=[(None, None), (None, None), (0.0, None)],
        method="highs",
    )
    if res.status != 0:
        raise ValueError(f"chebyshev_center: LP failed ({res.message})")
    return res.x[:2].copy(), float(res.x[2])


def _box(c: np.ndarray, half_width: float) -> tuple[np.ndarray, np.ndarray]:
    G = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    return G, np.array([c[0], -c[0], c[1], -c[1]]) + half_width


@dataclass(frozen=True, eq=False)
class SupportPolygon:
    """A support region: kind, hull vertices and the ZMP constraint ``G p <= h``."""

    kind: str
    vertices: np.ndarray  # (k, 2): CCW hull (k >= 3), segment ends (2), point (1), none (0)
    G: np.ndarray  # (m, 2), unit-norm rows
    h: np.ndarray  # (m,)
    margin: float  # requested margin
    margin_clipped: bool  # True: margin not honoured, set collapsed around inner_point
    inner_point: np.ndarray | None  # Chebyshev centre / segment midpoint / point; None if 'none'
    inner_radius: float  # clearance of inner_point to the (unshrunk) boundary; 0 if degenerate

    @property
    def is_empty(self) -> bool:
        """True for flight ('none'): no support, the ZMP is undefined."""
        return self.kind == "none"

    def violation(self, p) -> np.ndarray | float:
        """max_i (G p - h)_i for p (2,) or (N, 2); +inf for 'none'."""
        q = np.asarray(p, dtype=float)
        single = q.ndim == 1
        q = np.atleast_2d(q)[:, :2]
        if self.is_empty:
            out = np.full(len(q), np.inf)
        else:
            out = np.max(q @ self.G.T - self.h, axis=1)
        return float(out[0]) if single else out

    def contains(self, p, tol: float = 1e-9) -> bool | np.ndarray:
        """True if ``G p <= h + tol`` (vectorised over (N, 2)); always False for 'none'."""
        v = self.violation(p)
        return bool(v <= tol) if np.ndim(v) == 0 else v <= tol


def support_polygon(
    points,
    margin: float = 0.0,
    *,
    line_tolerance: float = 1e-3,
    point_tolerance: float = 1e-3,
    tol: float = GEOM_TOL,
) -> SupportPolygon:
    """Support region of 2-D contact points, shrunk by ``margin`` (see module docstring)."""
    if margin < 0.0:
        raise ValueError(f"margin must be >= 0, got {margin}")
    v = hull_vertices(points, tol)
    k = len(v)
    kind = _KIND_BY_COUNT.get(k, "polygon")
    if k == 0:
        return SupportPolygon(kind, v, np.zeros((0, 2)), np.zeros(0), margin, False, None, 0.0)
    if k == 1:
        G, h = _box(v[0], point_tolerance)
        return SupportPolygon(kind, v, G, h, margin, margin > 0.0, v[0].copy(), 0.0)
    if k == 2:
        a, b = v
        length = float(np.linalg.norm(b - a))
        u = (b - a) / length
        n = np.array([-u[1], u[0]])
        mid = 0.5 * (a + b)
        if margin > 0.0 and length - 2.0 * margin < tol:
            G, h = _box(mid, point_tolerance)
            return SupportPolygon(kind, v, G, h, margin, True, mid, 0.0)
        G = np.array([n, -n, u, -u])
        h = np.array(
            [n @ a + line_tolerance, -(n @ a) + line_tolerance, u @ b - margin, -(u @ a) - margin]
        )
        return SupportPolygon(kind, v, G, h, margin, False, mid, 0.0)
    G, h0 = polygon_halfplanes(v)
    c, r = chebyshev_center(G, h0)
    if margin > 0.0 and margin > r - tol:
        G, h = _box(c, min(point_tolerance, r / np.sqrt(2.0)))
        return SupportPolygon(kind, v, G, h, margin, True, c, r)
    return SupportPolygon(kind, v, G, h0 - margin, margin, False, c, r)
