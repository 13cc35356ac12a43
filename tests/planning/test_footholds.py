"""Tests for alma.planning.footholds (whole-body-COM referenced foothold QP)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import alma.planning.footholds as fh
from alma.planning.footholds import (
    FootholdParams,
    arc_displacement,
    plan_footholds,
    project_onto_region,
    reach_violation,
    rot2,
)

HIPS = {"LF": (0.30, 0.20), "RF": (0.30, -0.20), "LH": (-0.30, 0.20), "RH": (-0.30, -0.20)}
LEGS = tuple(HIPS)
MIRROR = {"LF": "RF", "RF": "LF", "LH": "RH", "RH": "LH"}
H, G = 0.5, 9.81
IP = math.sqrt(H / G)


def plan(
    legs=LEGS,
    *,
    com=(0.0, 0.0),
    vel=(0.0, 0.0),
    h=H,
    yaw=0.0,
    v_des=(0.0, 0.0),
    wz=0.0,
    ttd=0.2,
    stance=0.48,
    previous=None,
    params=None,
    **kw,
):
    ttd = ttd if isinstance(ttd, dict) else {leg: ttd for leg in legs}
    stance = stance if isinstance(stance, dict) else {leg: stance for leg in legs}
    return plan_footholds(
        legs,
        HIPS,
        com,
        vel,
        h,
        yaw,
        v_des,
        wz,
        ttd,
        stance,
        previous,
        params or FootholdParams(weight_prev=0.0),
        **kw,
    )


def hip_projection(leg, com=(0.0, 0.0), yaw=0.0):
    return np.asarray(com) + rot2(yaw) @ np.asarray(HIPS[leg])


def test_zero_velocity_footholds_are_hip_projections():
    for com, yaw in (((0.0, 0.0), 0.0), ((1.2, -0.4), 0.7), ((-3.0, 2.0), -2.5)):
        p = plan(com=com, yaw=yaw, base_xy=com)
        assert p.ok, p.message
        for leg in LEGS:
            np.testing.assert_allclose(p.footholds[leg], hip_projection(leg, com, yaw), atol=1e-9)
            np.testing.assert_allclose(p.references[leg], p.footholds[leg], atol=1e-9)
            np.testing.assert_allclose(p.reach_centers[leg], p.footholds[leg], atol=1e-9)
            assert not p.constraint_active[leg]


def test_com_shift_by_the_arm_shifts_footholds_by_the_same_amount():
    base = np.array([0.5, 0.2])
    p0 = plan(com=base, base_xy=base)
    p1 = plan(com=base + [0.05, 0.0], base_xy=base)  # the arm moved the whole-body COM forward
    for leg in LEGS:
        np.testing.assert_allclose(p1.footholds[leg] - p0.footholds[leg], [0.05, 0.0], atol=1e-9)
        # the reach region stays attached to the kinematic hip (base), not to the COM
        np.testing.assert_allclose(p1.reach_centers[leg], p0.reach_centers[leg], atol=1e-12)
    # without base_xy the regions follow the COM-referenced hip projection
    p2 = plan(com=base + [0.05, 0.0])
    for leg in LEGS:
        np.testing.assert_allclose(p2.reach_centers[leg], p1.footholds[leg], atol=1e-9)


@pytest.mark.parametrize("frame", ["base", "world"])
def test_forward_velocity_feedforward_is_v_T_over_2(frame):
    v, T = 0.3, 0.48
    p0 = plan(ttd=0.0)
    p = plan(v_des=(v, 0.0), vel=(v, 0.0), ttd=0.0, stance=T, velocity_frame=frame)
    for leg in LEGS:
        np.testing.assert_allclose(p.footholds[leg] - p0.footholds[leg], [v * T / 2, 0], atol=1e-9)
    # with a time to touchdown the hip also travels v * t_td before the touchdown
    p = plan(v_des=(v, 0.0), vel=(v, 0.0), ttd=0.2, stance=T, velocity_frame=frame)
    for leg in LEGS:
        np.testing.assert_allclose(
            p.footholds[leg] - p0.footholds[leg], [v * (0.2 + T / 2), 0], atol=1e-9
        )


def test_base_frame_velocity_is_rotated_by_the_yaw():
    yaw, v, T = 1.0, 0.2, 0.4
    p0 = plan(yaw=yaw, ttd=0.0)
    p = plan(yaw=yaw, v_des=(v, 0.0), vel=rot2(yaw) @ [v, 0.0], ttd=0.0, stance=T)
    for leg in LEGS:
        np.testing.assert_allclose(
            p.footholds[leg] - p0.footholds[leg], rot2(yaw) @ [v * T / 2, 0.0], atol=1e-9
        )


@pytest.mark.parametrize("dv", [0.1, -0.1, 0.05])
def test_inverted_pendulum_feedback_sign(dv):
    v = 0.2
    p0 = plan(v_des=(v, 0.0), vel=(v, 0.0))
    p = plan(
        v_des=(v, 0.0), vel=(v + dv, 0.0), params=FootholdParams(weight_prev=0.0, feedback_gain=1.5)
    )
    for leg in LEGS:
        d = p.footholds[leg] - p0.footholds[leg]
        np.testing.assert_allclose(d, [1.5 * dv * IP, 0.0], atol=1e-9)
        assert np.sign(d[0]) == np.sign(dv)  # faster than commanded -> feet further ahead
    # lateral push: feet step towards the push
    p = plan(vel=(0.0, -0.1))
    assert all(p.footholds[leg][1] < p0.footholds[leg][1] for leg in LEGS)


def test_yaw_rate_rotates_footholds_about_the_com():
    com, yaw, wz, t = np.array([0.4, -0.3]), 0.3, 0.8, 0.25
    p = plan(com=com, yaw=yaw, wz=wz, ttd=t)
    for leg in LEGS:
        r = p.footholds[leg] - com
        np.testing.assert_allclose(r, rot2(yaw + wz * t) @ HIPS[leg], atol=1e-9)
        assert np.linalg.norm(r) == pytest.approx(np.linalg.norm(HIPS[leg]))
        assert p.touchdown_yaw[leg] == pytest.approx(yaw + wz * t)
    # per-leg touchdown times: each leg rotated by its own yaw_rate * t_td
    ttd = {"LF": 0.0, "RF": 0.1, "LH": 0.2, "RH": 0.3}
    p = plan(com=com, wz=wz, ttd=ttd)
    for leg in LEGS:
        np.testing.assert_allclose(
            p.footholds[leg] - com, rot2(wz * ttd[leg]) @ HIPS[leg], atol=1e-9
        )


def test_angular_feedforward_adds_the_hip_tangential_velocity():
    wz, T = 0.6, 0.4
    base = plan(wz=wz, ttd=0.0, stance=T)
    p = plan(
        wz=wz, ttd=0.0, stance=T, params=FootholdParams(weight_prev=0.0, angular_feedforward=True)
    )
    for leg in LEGS:
        x, y = HIPS[leg]
        np.testing.assert_allclose(
            p.footholds[leg] - base.footholds[leg], wz * np.array([-y, x]) * T / 2, atol=1e-9
        )


def test_arc_displacement_matches_numerical_integration():
    v_B, yaw, wz, t = np.array([0.4, 0.1]), 0.5, 1.3, 0.7
    s = np.linspace(0.0, t, 20001)
    vel = np.array([rot2(yaw + wz * si) @ v_B for si in s])
    num = np.trapezoid(vel, s, axis=0)
    np.testing.assert_allclose(arc_displacement(v_B, yaw, wz, t), num, atol=1e-8)
    np.testing.assert_allclose(
        arc_displacement(v_B, yaw, 1e-12, t), rot2(yaw) @ v_B * t, atol=1e-12
    )
    p = plan(v_des=v_B, vel=rot2(yaw) @ v_B, yaw=yaw, wz=wz, ttd=t, stance=0.0)
    for leg in LEGS:
        np.testing.assert_allclose(
            p.footholds[leg], num + rot2(yaw + wz * t) @ HIPS[leg], atol=1e-7
        )


def _assert_kkt_box(plan_, ext):
    """Solution = reference clipped in the yaw frame, and r - p in the normal cone of the box."""
    for leg in plan_.footholds:
        R = rot2(plan_.touchdown_yaw[leg])
        c = plan_.reach_centers[leg]
        q = R.T @ (plan_.footholds[leg] - c)
        r = R.T @ (plan_.references[leg] - c)
        np.testing.assert_allclose(q, np.clip(r, -np.array(ext), ext), atol=1e-7)
        g = r - q  # negative cost gradient / (2 w): must point outwards through active faces
        for k in range(2):
            upper, lower = q[k] >= ext[k] - 1e-7, q[k] <= -ext[k] + 1e-7
            if not (upper or lower):  # interior: no gradient
                assert abs(g[k]) < 1e-7
            elif upper and not lower:  # only the upper face active: multiplier >= 0
                assert g[k] >= -1e-9
            elif lower and not upper:
                assert g[k] <= 1e-9


@pytest.mark.parametrize("solver", ["quadprog", "daqp"])
def test_references_outside_reach_are_projected_onto_the_boundary(solver):
    ext = (0.15, 0.12)
    params = FootholdParams(reach_half_extent=ext, weight_prev=0.0, solver=solver)
    p = plan(yaw=0.4, v_des=(1.0, 0.0), vel=(2.0, 0.8), stance=0.5, params=params)
    assert p.ok, p.message
    assert all(p.constraint_active.values())
    viol = reach_violation(p, params)
    assert all(-1e-7 <= v <= 1e-7 for v in viol.values())  # on the boundary
    _assert_kkt_box(p, ext)
    # both solvers agree
    other = "daqp" if solver == "quadprog" else "quadprog"
    q = plan(
        yaw=0.4,
        v_des=(1.0, 0.0),
        vel=(2.0, 0.8),
        stance=0.5,
        params=FootholdParams(reach_half_extent=ext, weight_prev=0.0, solver=other),
    )
    for leg in LEGS:
        np.testing.assert_allclose(p.footholds[leg], q.footholds[leg], atol=1e-7)


def test_polygon_reach_region_and_projection():
    tri = [(-0.1, -0.1), (0.15, -0.1), (-0.1, 0.12)]
    params = FootholdParams(reach_polygon=tri, weight_prev=0.0)
    p = plan(vel=(1.0, 1.0), params=params)
    G_Y, h_Y = fh._region_halfplanes(params)
    for leg in LEGS:
        q = p.footholds[leg] - p.reach_centers[leg]
        r = p.references[leg] - p.reach_centers[leg]
        assert np.max(G_Y @ q - h_Y) <= 1e-7
        np.testing.assert_allclose(q, project_onto_region(r, G_Y, h_Y), atol=1e-7)
        # brute-force check: no feasible grid point is closer to the reference
        xs = np.linspace(-0.1, 0.15, 101)
        grid = np.array([(x, y) for x in xs for y in np.linspace(-0.1, 0.12, 101)])
        grid = grid[np.max(grid @ G_Y.T - h_Y, axis=1) <= 0]
        assert np.linalg.norm(q - r) <= np.min(np.linalg.norm(grid - r, axis=1)) + 1e-9
    # per-leg override
    p = plan(vel=(1.0, 1.0), reach_polygons={"LF": [(0, 0), (0.01, 0), (0, 0.01)]})
    q = p.footholds["LF"] - p.reach_centers["LF"]
    assert q[0] >= -1e-9 and q[1] >= -1e-9 and q.sum() <= 0.01 + 1e-9


def test_previous_foothold_smoothing():
    prev = {leg: hip_projection(leg) + [0.04, -0.02] for leg in LEGS}
    params = FootholdParams(weight_ref=1.0, weight_prev=0.25)
    p = plan(previous=prev, params=params)
    for leg in LEGS:
        expect = (1.0 * hip_projection(leg) + 0.25 * prev[leg]) / 1.25
        np.testing.assert_allclose(p.footholds[leg], expect, atol=1e-9)
    p = plan(previous={"LF": prev["LF"]}, params=params)  # legs without a previous: reference
    np.testing.assert_allclose(p.footholds["RF"], hip_projection("RF"), atol=1e-9)


def test_solver_failure_returns_projected_references(monkeypatch):
    import quadprog

    def boom(*a, **k):
        raise ValueError("constraints are inconsistent, no solution")

    monkeypatch.setattr(quadprog, "solve_qp", boom)
    params = FootholdParams(weight_prev=0.0)
    p = plan(vel=(2.0, 0.0), params=params)
    assert not p.ok and "quadprog failed" in p.message
    _assert_kkt_box(p, params.reach_half_extent)


def test_any_number_of_legs_and_input_validation():
    hips = {f"L{i}": (0.3 - 0.3 * (i // 2), 0.2 * (1 - 2 * (i % 2))) for i in range(6)}
    legs = tuple(hips)
    p = plan_footholds(
        legs,
        hips,
        (0, 0),
        (0, 0),
        H,
        0.0,
        (0, 0),
        0.0,
        dict.fromkeys(legs, 0.1),
        dict.fromkeys(legs, 0.3),
    )
    assert p.ok and set(p.footholds) == set(legs)
    for leg in legs:
        np.testing.assert_allclose(p.footholds[leg], hips[leg], atol=1e-9)
    p = plan(legs=("LF",))
    assert set(p.footholds) == {"LF"}
    assert plan(legs=()).ok
    with pytest.raises(ValueError):
        plan(ttd=math.inf)
    with pytest.raises(ValueError):
        plan(com=(math.nan, 0.0))
    with pytest.raises(ValueError):
        plan(params=FootholdParams(weight_ref=0.0))
    with pytest.raises(ValueError):
        plan(velocity_frame="body")


fin = lambda lo, hi: st.floats(lo, hi, allow_nan=False, allow_infinity=False)  # noqa: E731
vec = lambda lo, hi: st.tuples(fin(lo, hi), fin(lo, hi))  # noqa: E731
inputs = st.fixed_dictionaries(
    dict(
        com=vec(-2, 2),
        vel=vec(-1.5, 1.5),
        h=fin(0.2, 0.7),
        yaw=fin(-math.pi, math.pi),
        v_des=vec(-1, 1),
        wz=fin(-1.5, 1.5),
        ttd=fin(0.0, 0.5),
        stance=fin(0.0, 0.8),
    )
)


@settings(max_examples=150, deadline=None)
@given(inputs, vec(0.0, 0.2), st.booleans(), st.sampled_from(["quadprog", "daqp"]))
def test_random_inputs_satisfy_reach_and_match_inside_references(inp, ext, with_base, solver):
    params = FootholdParams(reach_half_extent=ext, weight_prev=0.0, solver=solver)
    base = (inp["com"][0] + 0.03, inp["com"][1] - 0.02) if with_base else None
    p = plan(**inp, params=params, base_xy=base)
    assert p.ok, p.message
    assert all(v <= 1e-7 for v in reach_violation(p, params).values())
    _assert_kkt_box(p, ext)
    for leg in LEGS:
        R = rot2(p.touchdown_yaw[leg])
        r = R.T @ (p.references[leg] - p.reach_centers[leg])
        if np.all(np.abs(r) <= ext):  # reference inside -> solution equals it
            np.testing.assert_allclose(p.footholds[leg], p.references[leg], atol=1e-7)


@settings(max_examples=100, deadline=None)
@given(inputs)
def test_mirror_symmetric_inputs_give_mirrored_footholds(inp):
    def m(v):
        return (v[0], -v[1])

    mirrored = dict(
        inp,
        com=m(inp["com"]),
        vel=m(inp["vel"]),
        v_des=m(inp["v_des"]),
        yaw=-inp["yaw"],
        wz=-inp["wz"],
    )
    a, b = plan(**inp), plan(**mirrored)
    for leg in LEGS:
        np.testing.assert_allclose(b.footholds[MIRROR[leg]], m(a.footholds[leg]), atol=1e-7)
    # symmetric state (COM on the axis, straight motion) -> left/right mirrored in one plan
    s = plan(com=(0.3, 0.0), vel=(0.9, 0.0), v_des=(0.5, 0.0), stance=0.6)
    for leg in ("LF", "LH"):
        np.testing.assert_allclose(s.footholds[MIRROR[leg]], m(s.footholds[leg]), atol=1e-9)
