"""The reach governor's core (`alma/planning/reach_limit.py`): the band scale's exact maths, the
state's bookkeeping and the closed loop of a shoulder driven by the governed command."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from alma.common.layouts import REACH_GOVERNOR_STATE as STATE
from alma.planning.reach_limit import (
    ArmReach,
    GovernorParams,
    ahead_scale,
    band_scale,
    initial_state,
    shoulder_displacement,
    step,
    summary,
    wrist_centre,
)

coord = st.floats(-1.0, 1.0, allow_nan=False)
vec3 = st.tuples(coord, coord, coord).map(np.array)
INNER, OUTER = 0.25, 0.64


def _d(a, b, s):
    return float(np.linalg.norm(a + s * b))


@settings(max_examples=300, deadline=None)
@given(a=vec3, b=vec3)
def test_band_scale_keeps_the_path_in_the_widened_band_and_is_the_largest(a, b):
    d0 = float(np.linalg.norm(a))
    assume(d0 > 0.05)  # (S at W: no direction is "away")
    lo, hi = min(INNER, d0), max(OUTER, d0)
    s = band_scale(a, b, INNER, OUTER)
    assert 0.0 <= s <= 1.0
    for sigma in np.linspace(0.0, s, 41):
        assert lo - 1e-9 <= _d(a, b, sigma) <= hi + 1e-9
    if s < 1.0 and np.linalg.norm(b) > 1e-3:  # a little farther leaves the band
        d = _d(a, b, s + 1e-6 / np.linalg.norm(b))
        assert d > hi or d < lo


def test_band_scale_cases():
    a = np.array([0.5, 0.0, 0.0])
    assert band_scale(a, np.zeros(3), INNER, OUTER) == 1.0  # no motion
    # outward along a: stops at the outer bound, s = (0.64 − 0.5)/0.28 = 0.5
    assert band_scale(a, np.array([0.28, 0.0, 0.0]), INNER, OUTER) == pytest.approx(0.5)
    # inward: stops at the inner bound, s = (0.5 − 0.25)/0.5
    assert band_scale(a, np.array([-0.5, 0.0, 0.0]), INNER, OUTER) == pytest.approx(0.5)
    # beyond the outer bound: outward and tangential motion stop, inward motion passes
    far = np.array([0.7, 0.0, 0.0])
    assert band_scale(far, np.array([0.1, 0.0, 0.0]), INNER, OUTER) == 0.0
    assert band_scale(far, np.array([0.0, 0.1, 0.0]), INNER, OUTER) == 0.0
    assert band_scale(far, np.array([-0.1, 0.0, 0.0]), INNER, OUTER) == 1.0
    # inside the inner bound: only motion away from W passes
    near = np.array([0.2, 0.0, 0.0])
    assert band_scale(near, np.array([-0.1, 0.0, 0.0]), INNER, OUTER) == 0.0
    assert band_scale(near, np.array([0.1, 0.0, 0.0]), INNER, OUTER) == 1.0


@given(a=vec3, b=vec3, yaw=st.floats(-math.pi, math.pi), ahead=st.floats(0.0, 0.5))
def test_ahead_scale_keeps_w_ahead_of_s_and_is_the_largest(a, b, yaw, ahead):
    e = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    s = ahead_scale(a, b, e, ahead)
    bound = min(ahead, -float(a @ e))
    assert 0.0 <= s <= 1.0
    assert -float((a + s * b) @ e) >= bound - 1e-9
    if s < 1.0:  # exactly on the bound: farther crosses it
        assert -float((a + s * b) @ e) == pytest.approx(bound, abs=1e-9)
        assert float(b @ e) > 0.0


@given(yaw=st.floats(-math.pi, math.pi), vx=coord, vy=coord, w=coord, T=st.floats(0.1, 2.0))
def test_shoulder_displacement_rotates_the_command_and_adds_the_spin(yaw, vx, vy, w, T):
    r_BS = np.array([0.3, -0.01, 0.3])
    b = shoulder_displacement(np.array([vx, vy, w]), yaw, r_BS, T)
    c, s = math.cos(yaw), math.sin(yaw)
    expected = T * (np.array([c * vx - s * vy, s * vx + c * vy, 0.0]) + np.cross([0, 0, w], r_BS))
    np.testing.assert_allclose(b, expected, atol=1e-12)


ARM = ArmReach(s_B=np.array([0.3, 0.0, 0.3]), w_G=np.array([-0.2, 0.0, 0.0]), reach=0.72)
PARAMS = GovernorParams(ARM, margin=0.08, inner_reach=0.17, horizon=1.0, rise_time=0.5)


def test_wrist_centre_is_the_held_pose_plus_the_rotated_offset():
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(wrist_centre([1.0, 2.0, 3.0], R, ARM.w_G), [1.0, 1.8, 3.0])


def _target(base_xy=(0.0, 0.0)):
    """p_IG such that W is 0.4 m in front of S at the same height (R_IG = I)."""
    return np.array([base_xy[0] + 0.3 + 0.4 + 0.2, base_xy[1], 0.3])


def test_step_bookkeeping_and_bad_input():
    x = initial_state()
    I3 = np.eye(3)
    cmd = np.array([0.0, -0.2, 0.0])
    x = step(x, PARAMS, 1.0, 0.01, cmd, np.zeros(3), I3, _target(), I3)
    v = STATE.view(x)
    assert v["distance"][0] == pytest.approx(0.4)
    assert v["limit_outer"][0] == pytest.approx(0.64) and v["limit_inner"][0] == pytest.approx(0.25)
    assert v["scale"][0] == 1.0 and v["first_limited_s"][0] == -1.0  # far from the bound
    np.testing.assert_array_equal(v["command"], cmd)
    # S 0.5 m to the right of W: sqrt(0.4² + 0.5²) = 0.640 ≥ the bound: going right stops
    x = step(x, PARAMS, 2.0, 0.01, cmd, np.array([0.0, -0.5, 0.0]), I3, _target(), I3)
    v = STATE.view(x)
    assert v["scale"][0] < 0.2 and v["first_limited_s"][0] == 2.0
    assert v["limited_time_s"][0] == pytest.approx(0.01)
    # the scale comes back at most dt / rise_time per tick
    s = v["scale"][0]
    x = step(x, PARAMS, 2.01, 0.01, cmd, np.zeros(3), I3, _target(), I3)
    assert STATE.view(x)["scale"][0] == pytest.approx(s + 0.02)
    # inactive (gripper not in I): the command passes
    y = step(
        initial_state(),
        PARAMS,
        0.0,
        0.01,
        cmd,
        np.array([0, 0.6, 0]),
        I3,
        _target(),
        I3,
        active=False,
    )
    np.testing.assert_array_equal(STATE.view(y)["command"], cmd)
    # a non-finite input stops the base and is counted
    z = step(x, PARAMS, 3.0, 0.01, np.array([np.nan, 0, 0]), np.zeros(3), I3, _target(), I3)
    assert np.all(STATE.view(z)["command"] == 0.0) and STATE.view(z)["rejected_ticks"][0] == 1
    assert np.all(np.isfinite(z))


@settings(max_examples=15, deadline=None)
@given(heading=st.floats(0.0, 2 * math.pi), speed=st.floats(0.15, 0.6))
def test_closed_loop_shoulder_stops_inside_the_band(heading, speed):
    """A base that moves exactly as commanded, driven away in any direction: S stays inside the
    band and behind W (up to one tick's motion) and comes to rest near the bound it runs into."""
    dt, x, r_IB = 0.02, initial_state(), np.zeros(3)
    I3, p_IG = np.eye(3), _target()
    cmd = speed * np.array([math.cos(heading), math.sin(heading), 0.0])
    cmd[2] = 0.0
    for k in range(750):
        x = step(x, PARAMS, k * dt, dt, cmd, r_IB, I3, p_IG, I3)
        v = STATE.view(x)["command"]
        r_IB = r_IB + dt * np.array([v[0], v[1], 0.0])
        d = float(STATE.view(x)["distance"][0])
        assert PARAMS.inner - speed * dt - 1e-9 <= d <= PARAMS.outer + speed * dt + 1e-9
    a = r_IB + ARM.s_B - wrist_centre(p_IG, I3, ARM.w_G)
    d, ahead = float(np.linalg.norm(a)), -float(a[0])  # (heading e = x)
    assert ahead >= PARAMS.inner - speed * dt - 1e-9
    assert min(abs(d - PARAMS.outer), abs(d - PARAMS.inner), abs(ahead - PARAMS.inner)) < 0.02
    assert np.linalg.norm(STATE.view(x)["command"]) < 0.5 * speed


def test_summary_of_a_log():
    x0 = np.zeros(STATE.size)  # the log's first column, before the first update: skipped
    x1 = initial_state()
    v = STATE.view(x1)
    v["limit_outer"][0], v["limit_inner"][0], v["distance"][0] = 0.64, 0.25, 0.6
    x2 = x1.copy()
    v2 = STATE.view(x2)
    v2["scale"][0], v2["first_limited_s"][0], v2["limited_time_s"][0] = 0.3, 4.2, 0.5
    v2["distance"][0] = 0.63
    m = summary(np.arange(3.0), np.stack([x0, x1, x2], axis=1))
    assert m["reach_limited_s"] == 4.2 and m["reach_limited_time_s"] == 0.5
    assert m["reach_min_scale"] == 0.3
    assert m["reach_outer_clearance_min_m"] == pytest.approx(0.01)
    assert m["reach_inner_clearance_min_m"] == pytest.approx(0.35)
    assert summary(np.arange(2.0), np.stack([x0, x1], axis=1))["reach_limited_s"] is None
