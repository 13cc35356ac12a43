"""Tests for alma.planning.swing (swing trajectories, early touchdown rule)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from alma.planning.swing import SwingTrajectory, detect_touchdown

P0 = np.array([0.3, 0.2, 0.0])
P1 = np.array([0.42, 0.18, 0.0])


def _fd_check(traj, ts, h=1e-6, atol_v=1e-5, atol_a=1e-3):
    for t in ts:
        pm, vm, _ = traj.evaluate(t - h)
        pp, vp, _ = traj.evaluate(t + h)
        _, v, a = traj.evaluate(t)
        np.testing.assert_allclose(v, (pp - pm) / (2 * h), atol=atol_v)
        np.testing.assert_allclose(a, (vp - vm) / (2 * h), atol=atol_a)


def test_endpoints_zero_vertical_velocity_and_apex():
    tr = SwingTrajectory(P0, P1, t_liftoff=1.0, duration=0.32, apex_height=0.08)
    p, v, _ = tr.evaluate(1.0)
    np.testing.assert_allclose(p, P0, atol=1e-12)
    np.testing.assert_allclose(v, 0.0, atol=1e-12)
    p, v, a = tr.evaluate(1.32)
    np.testing.assert_allclose(p, P1, atol=1e-12)
    np.testing.assert_allclose(v, 0.0, atol=1e-12)
    ts = np.linspace(1.0, 1.32, 2001)
    z = np.array([tr.position(t)[2] for t in ts])
    assert z.max() == pytest.approx(0.08, abs=1e-9)
    assert tr.position(tr.t_apex)[2] == pytest.approx(0.08, abs=1e-12)
    assert np.all(z >= -1e-12)
    # holds outside the swing
    for t, q in ((0.5, P0), (2.0, P1)):
        p, v, a = tr.evaluate(t)
        np.testing.assert_allclose(p, q)
        assert not v.any() and not a.any()
    # x-y monotone towards the target (no overshoot)
    x = np.array([tr.position(t)[0] for t in ts])
    assert np.all(np.diff(x) >= -1e-12)
    assert tr.phase(1.16) == pytest.approx(0.5) and tr.phase(0.0) == 0.0 and tr.phase(9) == 1.0


def test_derivatives_match_finite_differences_and_c1():
    tr = SwingTrajectory(P0, [0.5, 0.1, 0.05], 0.0, 0.4, 0.1, ground_height=0.02)
    assert tr.apex_z == pytest.approx(0.15)
    _fd_check(tr, np.linspace(0.01, 0.39, 36))  # avoids the apex knot (0.2)
    # C1 across the apex knot: velocity continuous, and acceleration only jumps there
    e = 1e-9
    np.testing.assert_allclose(
        tr.evaluate(tr.t_apex - e)[1], tr.evaluate(tr.t_apex + e)[1], atol=1e-6
    )
    # equal end heights, apex at mid-swing: acceleration continuous at the apex too
    sym = SwingTrajectory(P0, P1, 0.0, 0.4, 0.1)
    np.testing.assert_allclose(sym.evaluate(0.2 - e)[2], sym.evaluate(0.2 + e)[2], atol=1e-5)


def test_two_dimensional_target_takes_the_ground_height():
    tr = SwingTrajectory(P0, (0.5, 0.2), 0.0, 0.3, 0.06, ground_height=0.1)
    np.testing.assert_allclose(tr.p_target, [0.5, 0.2, 0.1])
    assert tr.apex_z == pytest.approx(0.16)


def test_retarget_is_continuous_and_reaches_new_target():
    tr = SwingTrajectory(P0, P1, 0.0, 0.4, 0.08)
    for t_now in (0.05, 0.2, 0.3, 0.39):
        new = P1 + [0.05, -0.03, 0.02]
        rt = tr.retarget(t_now, new)
        p_old, v_old, _ = tr.evaluate(t_now)
        p_new, v_new, _ = rt.evaluate(t_now)
        np.testing.assert_allclose(p_new, p_old, atol=1e-12)
        np.testing.assert_allclose(v_new, v_old, atol=1e-9)
        assert rt.t_touchdown == tr.t_touchdown
        p, v, _ = rt.evaluate(rt.t_touchdown)
        np.testing.assert_allclose(p, new, atol=1e-12)
        np.testing.assert_allclose(rt.evaluate(rt.t_touchdown - 1e-9)[1], 0.0, atol=1e-5)
        if t_now < tr.t_apex:
            assert rt.position(rt.t_apex)[2] == pytest.approx(0.1)  # apex above the new target
        _fd_check(rt, np.linspace(t_now + 1e-3, 0.4 - 1e-3, 9))
    # chained retargets stay continuous
    a = tr.retarget(0.1, P1 + [0.02, 0, 0])
    b = a.retarget(0.15, P1 + [0.04, 0.01, 0])
    np.testing.assert_allclose(b.evaluate(0.15)[0], a.evaluate(0.15)[0], atol=1e-12)
    np.testing.assert_allclose(b.evaluate(0.15)[1], a.evaluate(0.15)[1], atol=1e-9)
    # frozen near touchdown / before lift-off
    assert tr.retarget(0.38, P1 + 0.1, min_remaining=0.05) is tr
    assert tr.retarget(0.5, P1 + 0.1) is tr
    pre = tr.retarget(-1.0, P1 + [0.1, 0, 0])
    np.testing.assert_allclose(pre.evaluate(0.0)[0], P0)
    np.testing.assert_allclose(pre.evaluate(0.4)[0], P1 + [0.1, 0, 0])


def test_invalid_arguments():
    for kw in (dict(duration=0.0), dict(apex_height=-0.1), dict(apex_phase=1.0)):
        args = dict(p_liftoff=P0, p_target=P1, t_liftoff=0.0, duration=0.3, apex_height=0.1)
        args.update(kw)
        with pytest.raises(ValueError):
            SwingTrajectory(**args)
    with pytest.raises(ValueError):
        SwingTrajectory([0, 0, math.nan], P1, 0.0, 0.3, 0.1)


fin = lambda lo, hi: st.floats(lo, hi, allow_nan=False, allow_infinity=False)  # noqa: E731
pt = st.tuples(fin(-1, 1), fin(-1, 1), fin(-0.1, 0.1))


@settings(max_examples=80, deadline=None)
@given(pt, pt, fin(-5, 5), fin(0.1, 1.0), fin(0.0, 0.2), fin(0.3, 0.7), fin(0.05, 0.95), pt)
def test_random_swings(p0, p1, t0, T, apex, apex_phase, s_re, p2):
    tr = SwingTrajectory(p0, p1, t0, T, apex, ground_height=0.0, apex_phase=apex_phase)
    np.testing.assert_allclose(tr.evaluate(t0)[0], p0, atol=1e-9)
    np.testing.assert_allclose(tr.evaluate(t0 + T)[0], p1, atol=1e-9)
    assert abs(tr.evaluate(t0)[1][2]) < 1e-9 and abs(tr.evaluate(t0 + T - 1e-12)[1][2]) < 1e-6
    ts = np.r_[np.linspace(t0, t0 + T, 401), tr.t_apex]
    z = np.array([tr.position(t)[2] for t in ts])
    top = max(0.0, p0[2], p1[2]) + apex
    assert z.max() <= top + 1e-9 and z.max() >= top - 1e-6
    _fd_check(tr, t0 + T * np.array([0.13, 0.37, 0.61, 0.88]), h=1e-6, atol_v=1e-4, atol_a=0.5)
    t_now = t0 + s_re * T
    rt = tr.retarget(t_now, p2)
    np.testing.assert_allclose(rt.evaluate(t_now)[0], tr.evaluate(t_now)[0], atol=1e-9)
    np.testing.assert_allclose(rt.evaluate(t_now)[1], tr.evaluate(t_now)[1], atol=1e-7)
    np.testing.assert_allclose(rt.evaluate(t0 + T)[0], p2, atol=1e-9)
    assert abs(rt.evaluate(t0 + T - 1e-12)[1][2]) < 1e-6


def test_detect_touchdown_rule():
    assert not detect_touchdown(0.3, True)  # too early: spurious contact after lift-off
    assert detect_touchdown(0.5, True)
    assert detect_touchdown(0.7, False, normal_force=60.0)
    assert not detect_touchdown(0.7, False, normal_force=10.0)
    assert not detect_touchdown(0.7, False)
    assert not detect_touchdown(0.3, False, normal_force=500.0)
    assert detect_touchdown(0.7, False, normal_force=25.0, force_threshold=20.0)
    assert not detect_touchdown(0.7, False, normal_force=500.0, force_threshold=None)
    assert not detect_touchdown(0.7, False, normal_force=math.nan)
    assert detect_touchdown(0.2, True, min_phase=0.1)
