"""Exact math of the stand controller's core."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from alma.control.gravity import contact_gravity_compensation, joint_pd

finite = st.floats(-10, 10, allow_nan=False)


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 4), st.integers(0, 2**31 - 1))
def test_static_equilibrium_holds_exactly(n_contacts, seed):
    rng = np.random.default_rng(seed)
    n_u = 24
    J_c = rng.normal(size=(3 * n_contacts, n_u))
    g = rng.normal(size=n_u)
    tau, lam = contact_gravity_compensation(g, J_c)
    S_T_tau = np.concatenate([np.zeros(6), tau])
    residual = g - S_T_tau - J_c.T @ lam
    if 3 * n_contacts >= 6:  # enough contact rows to carry the base wrench
        assert np.allclose(residual, 0, atol=1e-9)
    else:  # least squares: the base rows are as close as they can be; joint rows exact
        assert np.allclose(residual[6:], 0, atol=1e-9)
        assert np.allclose(J_c[:, :6] @ residual[:6], 0, atol=1e-8)


def test_no_contacts_is_plain_gravity_compensation():
    g = np.arange(24.0)
    tau, lam = contact_gravity_compensation(g, np.zeros((0, 24)))
    assert np.array_equal(tau, g[6:]) and lam.size == 0


@given(arrays(float, 3, elements=finite), arrays(float, 3, elements=finite))
def test_joint_pd(q, v):
    tau = joint_pd(q, v, np.zeros(3), np.array([1.0, 2.0, 3.0]), 0.5)
    assert np.allclose(tau, -np.array([1.0, 2.0, 3.0]) * q - 0.5 * v)
