"""The COM planner's fast support polygons give what support_polygon gives, and both what an
independent reference gives on degenerate feet."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from alma.planning.com_geometry import convex_hull, fast_support_polygon, hull_halfplanes
from alma.planning.support_polygon import support_polygon


def rows(G, h):
    """Half-planes as a sorted set (the CCW start vertex may differ)."""
    return np.array(sorted(map(tuple, np.round(np.column_stack([G, h]), 11))))


def same_polygon(a, b):
    assert a.kind == b.kind and a.margin == b.margin and a.margin_clipped == b.margin_clipped
    assert np.allclose(rows(a.G, a.h), rows(b.G, b.h), atol=1e-11)
    va, vb = (sorted(map(tuple, np.round(x.vertices, 11))) for x in (a, b))
    assert va == vb
    assert abs(a.inner_radius - b.inner_radius) < 1e-11
    if b.inner_point is not None and b.kind in ("point", "line", "triangle"):  # unique centre
        assert np.allclose(a.inner_point, b.inner_point, atol=1e-11)


def nasty_points(rng, n):
    """2..4 feet, sometimes (near-)duplicate or (near-)collinear: the fallback cases."""
    p = rng.uniform(-0.4, 0.4, (n, 3))
    kind = rng.integers(0, 5)
    if kind == 1:
        p[-1, :2] = p[0, :2] + rng.normal(0.0, 1e-6, 2)
    elif kind == 2 and n > 2:
        p[1, :2] = 0.5 * (p[0, :2] + p[2, :2]) + rng.normal(0.0, 1e-5, 2)
    elif kind == 3 and n > 3:
        p[3, :2] = p[:3, :2].mean(axis=0)  # interior point
    return p


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 4), st.sampled_from([0.0, 0.02, 0.1, 0.3]))
def test_fast_support_polygon_matches_support_polygon(seed, n, margin):
    pts = nasty_points(np.random.default_rng(seed), n)
    same_polygon(fast_support_polygon(pts, margin), support_polygon(pts, margin))


def test_fast_support_polygon_on_feet():
    feet = np.array([[0.35, 0.2, 0.0], [0.36, -0.21, 0.01], [-0.34, 0.2, 0.0], [-0.35, -0.19, 0.0]])
    for idx in ([0, 3], [1, 2], [0, 1, 2], [0, 1, 2, 3], [3, 1, 0, 2]):
        for m in (0.0, 0.02, 0.25):
            same_polygon(fast_support_polygon(feet[idx], m), support_polygon(feet[idx], m))
    for pts in (feet[:1], np.zeros((0, 3)), np.vstack([feet, feet[:1] + 0.1])):  # fallbacks
        same_polygon(fast_support_polygon(pts, 0.02), support_polygon(pts, 0.02))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 10))
def test_hull_halfplanes_match_support_polygon(seed, n):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-0.5, 0.5, (n, 2))
    if n > 3 and seed % 3 == 0:
        pts[:, 1] = 0.2 * pts[:, 0]  # collinear: line rows
    G, h = hull_halfplanes(pts)
    sp = support_polygon(pts, 0.0)
    assert np.allclose(rows(G, h), rows(sp.G, sp.h), atol=1e-11)


def test_convex_hull_is_ccw_and_drops_collinear_points():
    pts = [(0.0, 0.0), (1.0, 0.0), (0.5, 0.0), (1.0, 1.0), (0.0, 1.0), (0.5, 0.5)]
    assert convex_hull(pts) == [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]


# ------------------------------------------------------------------ an independent reference
# Degenerate feet (coincident, collinear, interior, on an edge) decide the kind by tolerances. The
# reference below shares no code with either implementation: the hull by brute force (a pair of
# points is an edge when no point lies on its outer side), the Chebyshev disk by scipy's HiGHS LP,
# the line and point supports from the module docstring of support_polygon. Inputs are built with
# their degeneracies far inside the tolerances (1e-9 m) and their generic gaps far outside (1 mm).
TOL, LINE_TOL, POINT_TOL = 1e-6, 1e-3, 1e-3


def reference_support(points, margin):
    """(kind, vertices (set), clipped, radius, contains(q)) of the support of 2-D points."""
    from scipy.optimize import linprog

    pts = []
    for p in map(tuple, np.asarray(points, float)[:, :2]):
        if all(np.hypot(p[0] - q[0], p[1] - q[1]) > TOL for q in pts):
            pts.append(p)
    if len(pts) == 1:
        c = np.array(pts[0])
        return "point", set(pts), margin > 0, 0.0, lambda q: np.abs(q - c).max() <= POINT_TOL
    a, b = max(
        ((p, q) for p in pts for q in pts), key=lambda pq: np.hypot(*np.subtract(pq[0], pq[1]))
    )
    a, b = np.array(a), np.array(b)
    u = (b - a) / np.linalg.norm(b - a)
    n = np.array([-u[1], u[0]])
    if all(abs(n @ (np.array(p) - a)) <= TOL for p in pts):  # collinear: a segment
        length = float(np.linalg.norm(b - a))
        if margin > 0 and length - 2 * margin < TOL:
            return "line", {tuple(a), tuple(b)}, True, 0.0, None
        return (
            "line",
            {tuple(a), tuple(b)},
            False,
            0.0,
            lambda q: abs(n @ (q - a)) <= LINE_TOL and u @ a + margin <= u @ q <= u @ b - margin,
        )
    rows = []  # outward unit normal, offset of every hull edge
    for p in pts:
        for q in pts:
            if p == q:
                continue
            e = np.subtract(q, p)
            nn = np.array([e[1], -e[0]]) / np.linalg.norm(e)
            if all(nn @ np.subtract(r, p) <= TOL for r in pts):
                rows.append((nn, float(nn @ p), p, q))
    vertices = {p for _, _, p, q in rows} | {q for _, _, p, q in rows}
    vertices = {
        v
        for v in vertices
        if not any(  # drop a vertex inside an edge's span
            nn @ v - h > -TOL
            and 0
            < np.subtract(v, p) @ np.subtract(q, p)
            < np.subtract(q, p) @ np.subtract(q, p) - TOL
            and v not in (p, q)
            for nn, h, p, q in rows
        )
    }
    G = np.array([r[0] for r in rows])
    h = np.array([r[1] for r in rows])
    res = linprog(
        [0, 0, -1],
        A_ub=np.column_stack([G, np.ones(len(G))]),
        b_ub=h,
        bounds=[(None, None), (None, None), (0, None)],
        method="highs",
    )
    radius = float(res.x[2])
    kind = {3: "triangle", 4: "quadrilateral"}[len(vertices)]
    if margin > 0 and margin > radius - TOL:
        return kind, vertices, True, radius, None
    return kind, vertices, False, radius, lambda q: bool(np.all(G @ q <= h - margin))


@st.composite
def degenerate_feet(draw):
    """2..4 feet with one deliberate degeneracy, at 1e-9 m (a triangle with two near-coincident
    corners, a point on an edge, a point inside, all collinear, all coincident), or a point
    1 mm..5 cm beyond an edge (a thin quadrilateral)."""
    r = draw(st.floats(0.1, 0.35))  # a triangle inscribed in a circle, corners >= 0.6 rad apart
    t0 = draw(st.floats(0.0, 2 * np.pi))
    g1 = draw(st.floats(0.6, 2.5))
    g2 = draw(st.floats(0.6, min(2.5, 2 * np.pi - 0.6 - g1)))
    a, b, c = (r * np.array([np.cos(t), np.sin(t)]) for t in (t0, t0 + g1, t0 + g1 + g2))
    tiny = draw(st.floats(-1e-9, 1e-9))
    s = draw(st.floats(0.1, 0.9))
    kind = draw(
        st.sampled_from(
            [
                "coincident_pair",
                "on_edge",
                "inside",
                "collinear",
                "all_coincident",
                "two",
                "beyond_edge",
            ]
        )
    )
    out = (
        draw(st.floats(1e-3, 0.05)) * np.array([(b - a)[1], -(b - a)[0]]) / np.linalg.norm(b - a)
    )  # (CCW: outward)
    feet = {
        "coincident_pair": [a, b, c, a + tiny],
        "on_edge": [a, b, c, a + s * (b - a) + tiny * np.array([-(b - a)[1], (b - a)[0]])],
        "inside": [a, b, c, (a + b + c) / 3],
        "collinear": [a, a + s * (b - a), b + tiny, a + 0.5 * s * (b - a)],
        "all_coincident": [a, a + tiny, a - tiny],
        "two": [a, a + tiny, b],
        "beyond_edge": [a, b, c, a + s * (b - a) + out],  # a quadrilateral, if a thin one
    }[kind]
    order = draw(st.permutations(range(len(feet))))
    return np.array([np.append(feet[i], 0.0) for i in order])


@settings(max_examples=150, deadline=None)
@given(degenerate_feet(), st.sampled_from([0.0, 0.02, 0.1, 0.3]), st.integers(0, 2**31 - 1))
def test_fast_support_polygon_on_degenerate_feet_matches_an_independent_reference(
    feet, margin, seed
):
    kind, vertices, clipped, radius, contains = reference_support(feet, margin)
    for sp in (fast_support_polygon(feet, margin), support_polygon(feet, margin)):
        assert sp.kind == kind and sp.margin_clipped == clipped
        got = {tuple(v) for v in sp.vertices}
        assert len(got) == len(vertices) and all(
            min(np.hypot(*np.subtract(g, v)) for v in vertices) < 1e-8 for g in got
        )
        assert abs(sp.inner_radius - radius) < 1e-7
        if contains is None:  # clipped: a small box around a point of the support
            assert sp.contains(sp.inner_point) and (kind == "point" or sp.inner_radius >= 0.0)
            continue
        rng = np.random.default_rng(seed)
        q = np.vstack([rng.uniform(-0.6, 0.6, (200, 2)), feet[:, :2]])
        inside = np.array([contains(x) for x in q])
        assert np.array_equal(sp.contains(q, tol=1e-7) | ~inside, np.ones(len(q), bool))  # ref ⊆ sp
        outside_by = sp.violation(q)
        assert np.all(inside | (outside_by > -1e-6))  # sp ⊆ ref (up to the boundary)
