"""Tests for alma.planning.support_polygon."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial import Delaunay

from alma.planning.support_polygon import (
    centroid,
    chebyshev_center,
    classify,
    hull_vertices,
    polygon_halfplanes,
    support_polygon,
)

TOL = 1e-6
AREA_KINDS = ("triangle", "quadrilateral", "polygon")

coord = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
grid = st.integers(-5, 5).map(lambda i: 0.2 * i)  # lattice: duplicates and collinear sets
point = st.one_of(st.tuples(coord, coord), st.tuples(grid, grid))
point_sets = st.lists(point, min_size=0, max_size=8).map(lambda p: np.array(p).reshape(-1, 2))


def _signed_area(v):
    x, y = v[:, 0], v[:, 1]
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


@settings(max_examples=200, deadline=None)
@given(point_sets)
def test_all_points_satisfy_unshrunk_constraint(pts):
    poly = support_polygon(pts, margin=0.0)
    assert poly.kind == classify(pts)
    assert not poly.margin_clipped
    if len(pts) == 0:
        assert poly.kind == "none" and poly.G.shape == (0, 2)
        return
    assert poly.kind != "none"
    np.testing.assert_allclose(np.linalg.norm(poly.G, axis=1), 1.0)
    assert np.all(poly.violation(pts) <= TOL)
    assert np.all(poly.contains(pts, tol=TOL))
    # hull vertices are input points
    for v in poly.vertices:
        assert np.min(np.linalg.norm(pts - v, axis=1)) < 1e-12


@settings(max_examples=200, deadline=None)
@given(point_sets)
def test_inner_points_strictly_inside_with_small_margin(pts):
    poly0 = support_polygon(pts)
    if poly0.kind in AREA_KINDS:
        assert _signed_area(poly0.vertices) > 0.0  # CCW
        r = poly0.inner_radius
        assume(r > 1e-4)
        m = 0.25 * r
        poly = support_polygon(pts, margin=m)
        assert not poly.margin_clipped
        # centroid clearance >= 2r/3 in 2-D (Minkowski-Radon), minus the margin
        assert poly.violation(centroid(poly.vertices)) < -0.1 * r
        assert poly.violation(poly.inner_point) == pytest.approx(-(r - m), abs=1e-7)
    elif poly0.kind == "line":
        a, b = poly0.vertices
        m = 0.1 * np.linalg.norm(b - a)
        poly = support_polygon(pts, margin=m)
        assert poly.violation(centroid(poly.vertices)) < 0.0
        assert poly.contains(0.5 * (a + b))


@settings(max_examples=200, deadline=None)
@given(point_sets, st.lists(st.tuples(coord, coord), min_size=1, max_size=10))
def test_points_outside_hull_violate(pts, queries):
    poly = support_polygon(pts)
    assume(poly.kind in AREA_KINDS and poly.inner_radius > 1e-4)
    c = poly.inner_point
    for v in poly.vertices:  # just beyond each vertex, away from the interior
        d = (v - c) / np.linalg.norm(v - c)
        assert not poly.contains(v + 1e-3 * d)
        assert poly.contains(v - min(1e-3, 0.5 * np.linalg.norm(v - c)) * d)  # on [c, v]
    tri = Delaunay(poly.vertices)  # independent inside test
    for q in np.array(queries):
        viol = poly.violation(q)
        if abs(viol) < 1e-7:
            continue
        assert (viol < 0) == (tri.find_simplex(q) >= 0)


@settings(max_examples=200, deadline=None)
@given(point_sets, st.floats(0.05, 0.9))
def test_margin_shrinks_polygon(pts, frac):
    poly0 = support_polygon(pts)
    assume(poly0.kind in AREA_KINDS and poly0.inner_radius > 1e-3)
    m = frac * poly0.inner_radius
    poly = support_polygon(pts, margin=m)
    assert not poly.margin_clipped
    G, h = polygon_halfplanes(poly0.vertices)
    for v, w, n in zip(poly0.vertices, np.roll(poly0.vertices, -1, axis=0), G):
        mid = 0.5 * (v + w)
        q = mid - 0.5 * m * n  # closer than m to this edge (inside unless the edge is short)
        assert not poly.contains(q)
        if poly0.contains(q):
            assert poly0.violation(q) > -m
        q_far = poly.inner_point + (poly0.inner_radius - m) * 0.999 * (
            mid - poly.inner_point
        ) / np.linalg.norm(mid - poly.inner_point)
        assert poly.contains(q_far)
    # shrunk set is a subset: its vertices-free test on random samples
    rng = np.random.default_rng(0)
    samples = rng.uniform(-1.2, 1.2, size=(200, 2))
    inside_m = poly.contains(samples)
    assert np.all(poly0.contains(samples[inside_m]))
    assert np.all(poly0.violation(samples[inside_m]) <= -m + 1e-9)


@settings(max_examples=100, deadline=None)
@given(point_sets, st.floats(1.0, 5.0))
def test_too_large_margin_collapses_to_inner_point(pts, factor):
    poly0 = support_polygon(pts)
    assume(poly0.kind in AREA_KINDS + ("line",))
    if poly0.kind == "line":
        m = factor * 0.5 * np.linalg.norm(poly0.vertices[1] - poly0.vertices[0])
    else:
        m = factor * poly0.inner_radius
    poly = support_polygon(pts, margin=m)
    assert poly.margin_clipped
    assert poly.contains(poly.inner_point)  # never an empty set
    assert poly0.contains(poly.inner_point)
    if poly0.kind != "line":  # the box lies inside the original polygon
        half = poly.h[0] - poly.inner_point[0]
        for sx in (-1, 1):
            for sy in (-1, 1):
                assert poly0.contains(poly.inner_point + half * np.array([sx, sy]), tol=1e-9)


@given(st.tuples(coord, coord), st.floats(0, 6.3), st.floats(0.1, 1.0))
def test_kind_is_invariant_under_rigid_motion(offset, angle, scale):
    base = np.array([[0.3, 0.2], [-0.3, 0.2], [-0.3, -0.2], [0.3, -0.2], [0.0, 0.2]])
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    for subset, kind in [
        (base, "quadrilateral"),
        (base[:3], "triangle"),
        (base[[0, 1, 4]], "line"),
        (base[[2, 2]], "point"),
    ]:
        moved = scale * subset @ rot.T + np.array(offset)
        assert classify(moved) == kind


def test_degenerate_inputs():
    assert classify([]) == "none"
    assert classify([[1.0, 2.0]]) == "point"
    assert classify([[1.0, 2.0], [1.0, 2.0]]) == "point"
    assert classify([[1.0, 2.0], [1.0 + 1e-9, 2.0]]) == "point"
    assert classify([[0, 0], [1, 1], [2, 2]]) == "line"
    assert classify([[0, 0], [2, 2], [1, 1], [1, 1], [0, 0]]) == "line"
    assert classify([[0, 0], [1, 0], [0, 1], [0, 1]]) == "triangle"
    square_with_edge_midpoints = [[0, 0], [0.5, 0], [1, 0], [1, 0.5], [1, 1], [0, 1], [0.5, 0.5]]
    assert classify(square_with_edge_midpoints) == "quadrilateral"
    assert len(hull_vertices(square_with_edge_midpoints)) == 4
    pentagon = [[np.cos(a), np.sin(a)] for a in np.linspace(0, 2 * np.pi, 5, endpoint=False)]
    assert classify(pentagon) == "polygon"
    # 3-D input: z is ignored
    assert classify([[0, 0, 5.0], [1, 0, -1.0], [0, 1, 0.3]]) == "triangle"
    line = support_polygon([[0, 0], [1, 1], [2, 2]])
    np.testing.assert_allclose(np.sort(line.vertices[:, 0]), [0, 2])


def test_flight_has_no_constraint_and_contains_nothing():
    poly = support_polygon(np.zeros((0, 2)))
    assert poly.is_empty and poly.inner_point is None
    assert not poly.contains([0.0, 0.0])
    assert not np.any(poly.contains(np.zeros((3, 2))))


def test_point_support_is_small_box():
    poly = support_polygon([[0.4, -0.1], [0.4, -0.1]], point_tolerance=1e-3)
    assert poly.kind == "point" and not poly.margin_clipped
    assert poly.contains([0.4 + 0.9e-3, -0.1 - 0.9e-3])
    assert not poly.contains([0.4 + 1.1e-3, -0.1])
    assert support_polygon([[0.4, -0.1]], margin=0.01).margin_clipped


def test_line_support_band_and_end_caps():
    a, b = np.array([0.0, 0.0]), np.array([1.0, 0.0])
    poly = support_polygon([a, b], margin=0.1, line_tolerance=1e-3)
    assert poly.kind == "line" and not poly.margin_clipped
    assert poly.contains([0.5, 0.9e-3]) and poly.contains([0.5, -0.9e-3])
    assert not poly.contains([0.5, 2e-3])
    assert poly.contains([0.11, 0.0]) and poly.contains([0.89, 0.0])
    assert not poly.contains([0.05, 0.0]) and not poly.contains([0.95, 0.0])
    assert not poly.contains([1.2, 0.0])
    clipped = support_polygon([a, b], margin=0.6)
    assert clipped.margin_clipped
    np.testing.assert_allclose(clipped.inner_point, [0.5, 0.0])
    assert clipped.contains([0.5, 0.0])


def test_square_margin_and_chebyshev():
    sq = [[0, 0], [2, 0], [2, 1], [0, 1]]
    G, h = polygon_halfplanes(np.array(sq, dtype=float))
    c, r = chebyshev_center(G, h)
    assert r == pytest.approx(0.5)
    assert c[1] == pytest.approx(0.5)
    np.testing.assert_allclose(centroid(np.array(sq, dtype=float)), [1.0, 0.5])
    poly = support_polygon(sq, margin=0.2)
    assert poly.contains([0.21, 0.5]) and not poly.contains([0.19, 0.5])
    assert poly.contains([1.0, 0.79]) and not poly.contains([1.0, 0.81])
    assert support_polygon(sq, margin=0.5).margin_clipped
    with pytest.raises(ValueError):
        support_polygon(sq, margin=-0.1)
