"""The COM planner's fast support polygons give what support_polygon gives."""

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
