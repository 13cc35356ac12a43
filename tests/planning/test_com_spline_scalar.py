"""The spline's scalar fast path (`evaluate(t)`, `evaluate_all(t)`) is the vectorised path bit for
bit: the 400 Hz references use it, the shipped runs must not move."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from alma.planning.com_spline import QuinticSpline


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(0.01, 0.7), min_size=1, max_size=8),
    st.floats(-1.0, 1.0),
    st.integers(0, 2**32 - 1),
    st.lists(st.floats(-0.5, 6.0), min_size=1, max_size=12),
)
def test_scalar_path_is_the_vector_path_bit_for_bit(durations, t0, seed, times):
    breaks = t0 + np.concatenate([[0.0], np.cumsum(durations)])
    coeffs = np.random.default_rng(seed).normal(size=(len(durations), 3, 6))
    spline = QuinticSpline(breaks, coeffs)
    for t in [*times, *breaks]:  # inside, outside (clamped) and at every break
        t = t0 + t if t not in breaks else t
        p, v, a = spline.evaluate_all(t)
        for order, got in enumerate((p, v, a)):
            want = spline.evaluate(np.array([t]), order)[0]
            np.testing.assert_array_equal(spline.evaluate(t, order), want)
            np.testing.assert_array_equal(got, want)


@given(st.lists(st.floats(-1e3, 1e3), min_size=6, max_size=6))
def test_cross3_is_numpys_cross_bit_for_bit(v):
    from alma.planning.planner_params import cross3

    a, b = np.array(v[:3]), np.array(v[3:])
    np.testing.assert_array_equal(cross3(a, b), np.cross(a, b))
