"""The state estimator alone on synthetic runs (issue 15's acceptance for the filter):
standing still with a noisy, biased IMU; Pronto's 2 s drop and a landing; bad samples, slips,
divergence and the unobservable directions. The recorded trot is in test_estimator_replay.py."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from alma.estimation.estimator_layout import (
    DIVERGED_COVARIANCE,
    DIVERGED_INNOVATION,
    ERROR,
    STATUS,
    EstimatorConfig,
    EstimatorInputs,
)
from alma.robot.sensor_models import ImuSpec
from tests.estimation.synthetic import DT, G, Motion, Run, attitude_error_deg, standing_feet, tilted

MTI = ImuSpec()


def stand(seconds: float, seed: int, config=None, R=None, p=(0.3, -0.2, 0.55), spec=MTI, every=1):
    """Standing still: (run, [(k, output)])."""
    R = tilted() if R is None else R
    m = Motion(R, np.array(p, float), np.zeros(3))
    feet = standing_feet(m.p, R, 0.0)
    run, outs = Run(spec, seed, config), []
    for k in range(int(round(seconds / DT))):
        out = run.step(m, feet)
        if k % every == 0:
            outs.append((k, out))
    return run, m, outs


def _check_standing(seconds: float, seed: int):
    run, m, outs = stand(seconds, seed, every=40)
    drift = max(np.linalg.norm(o.q[4:7] - m.p) for _, o in outs)
    tilt = max(np.abs(attitude_error_deg(o.q[0:4], m.R)[:2]).max() for _, o in outs)
    print(
        f"{seconds:.0f} s standing (seed {seed}): position drift {1000 * drift:.2f} mm, "
        f"roll/pitch error ≤ {tilt:.3f}°"
    )
    assert drift <= 0.01
    assert tilt <= 0.2
    assert outs[-1][1].status_value("diverged") == 0


def test_standing_still_with_a_noisy_biased_imu():
    _check_standing(10.0, 7)  # the short form; the 60 s over seeds below (--run-slow)


@pytest.mark.slow
@settings(max_examples=5)
@given(st.integers(0, 2**31 - 1))
def test_standing_60_s_with_a_noisy_biased_imu(seed):
    _check_standing(60.0, seed)


def drop_and_land(seed: int, fall_s: float = 2.0, stand_s: float = 2.0, land_g: float = 15.0):
    """Pronto's IMU test on legs: stand on a platform, 2 s of free fall, land (telescopic legs take
    `land_g` of deceleration, inside the MTi's 20 g), stand. Returns (errors in m by phase, run)."""
    h = 0.5 * 9.81 * fall_s**2  # 19.62 m
    R = tilted(0.5, -1.0, 10.0)
    p0 = np.array([0.0, 0.0, 0.55 + h])
    run = Run(MTI, seed)
    feet_top = standing_feet(p0, R, h)
    err = {}
    m = Motion(R, p0.copy(), np.zeros(3))
    for _ in range(int(stand_s / DT)):
        out = run.step(m, feet_top)
    air = np.full((4, 3), np.nan)
    p, v = p0.copy(), np.zeros(3)
    for _ in range(int(round(fall_s / DT))):
        p, v = p + v * DT + 0.5 * G * DT**2, v + G * DT
        out = run.step(Motion(R, p.copy(), v.copy()), air)
    err["touchdown"] = out.q[4:7] - p
    ground = standing_feet(p, R, 0.0)  # the contact points of this landing
    a = land_g * 9.81
    while v[2] < 0:
        v_new = np.minimum(v + np.array([0, 0, a * DT]), [0, 0, 0])
        p, v = p + 0.5 * (v + v_new) * DT, v_new
        out = run.step(Motion(R, p.copy(), v.copy()), ground)
    err["stopped"] = out.q[4:7] - p
    for _ in range(int(1.0 / DT)):
        out = run.step(Motion(R, p.copy(), np.zeros(3)), ground)
    err["after 1 s"] = out.q[4:7] - p
    return err, out


def _drops(seeds, stand_s: float = 2.0) -> list[float]:
    """The worst landing-height error (m) of each seed's drop, printed; none diverges."""
    worst = []
    for seed in seeds:
        err, out = drop_and_land(seed, stand_s=stand_s)
        print(
            f"drop (seed {seed}, {stand_s:g} s standing first): "
            + ", ".join(
                f"{k} Δz {1000 * e[2]:+.1f} mm |Δxy| {1000 * np.linalg.norm(e[:2]):.1f} mm"
                for k, e in err.items()
            )
        )
        assert out.status_value("diverged") == 0
        worst.append(max(abs(e[2]) for e in err.values()))
    return worst


def test_drop_2_s_and_landing():
    """Pronto's test: a 2 s drop and the landing, for fixed IMU draws (seeds 0-5), after 2 s of
    standing. Every phase within Pronto's 5 cm; once landed ("stopped", "after 1 s") within
    3 mm over seeds 0-19. The error at the touchdown instant is the 2 s of free fall's dead
    reckoning, ≈ 2 s² × the vertical accelerometer-bias error left after the stand: after 2 s
    standing the filter's σ(b_a,z) is still 10.8 mm/s² (prior 15), and over seeds 0-19 three
    touchdowns are beyond 2 cm (seed 6: b_a,z off by 13.2 mm/s², touchdown +32.8 mm). Standing
    10 s first (below) brings σ(b_a,z) to 5.9 mm/s²."""
    assert max(_drops(range(6))) <= 0.05


@pytest.mark.slow
def test_drop_2_s_and_landing_over_20_imu_draws():
    """Issue 15's 2 cm over 20 IMU draws, with the robot standing 10 s before the drop (the
    filter's vertical accelerometer bias learnt: see above): 20 of 20 within 2 cm."""
    assert max(_drops(range(20), stand_s=10.0)) <= 0.02


def test_step_is_pure():
    run, m, _ = stand(0.5, 3)
    u = run.inputs(m, standing_feet(m.p, m.R, 0.0))
    memory = run.memory.copy()
    a, out_a = run.est.step(memory, u)
    b, out_b = run.est.step(memory, u)
    assert np.array_equal(memory, run.memory)  # the input memory is not touched
    assert np.array_equal(a, b) and np.array_equal(out_a.state, out_b.state)


def _replace(u: EstimatorInputs, **changes) -> EstimatorInputs:
    return EstimatorInputs(**{**u.__dict__, **changes})


def test_a_non_finite_imu_sample_is_rejected_and_the_last_one_used():
    run, m, _ = stand(1.0, 5)
    feet = standing_feet(m.p, m.R, 0.0)
    memory, u_prev = run.memory.copy(), run.inputs(m, feet)
    memory, _ = run.est.step(memory, u_prev)
    u = run.inputs(m, feet)
    bad = _replace(u, imu=np.array([np.nan, 0, 0, 0, np.inf, 0]))
    m_bad, out_bad = run.est.step(memory, bad)
    m_held, out_held = run.est.step(memory, _replace(u, imu=u_prev.imu))
    assert (
        out_bad.status_value("imu_rejected_now") == 1 and out_bad.status_value("imu_rejected") == 1
    )
    assert np.all(np.isfinite(out_bad.state))
    np.testing.assert_array_equal(
        out_bad.state, out_held.state
    )  # the prediction goes on with the held sample
    _, out_next = run.est.step(m_bad, u)
    assert (
        out_next.status_value("imu_rejected_now") == 0
        and out_next.status_value("imu_rejected") == 1
    )


def test_non_finite_encoders_skip_the_update_and_hold_the_joints():
    run, m, _ = stand(1.0, 5)
    u = run.inputs(m, standing_feet(m.p, m.R, 0.0))
    q_j = np.full(18, np.nan)
    m_bad, out = run.est.step(
        run.memory, _replace(u, joint_positions=q_j, foot_positions=np.full((4, 3), np.nan))
    )
    assert (
        out.status_value("encoder_rejected_now") == 1 and out.status_value("encoder_rejected") == 1
    )
    assert np.all(np.isfinite(out.state))
    np.testing.assert_array_equal(out.q[7:], run.est.output(run.memory).q[7:])
    assert np.linalg.norm(out.q[4:7] - m.p) < 0.005


@settings(max_examples=3)
@given(st.sampled_from([0, 1, 2, 3]), st.floats(0.1, 1.0))
def test_a_slipping_foot_is_down_weighted_and_the_estimate_does_not_jump(foot, speed):
    run, m, outs = stand(1.0, 11)
    feet = standing_feet(m.p, m.R, 0.0)
    before = outs[-1][1]
    worst_v, worst_p = 0.0, 0.0
    for k in range(int(0.2 / DT)):  # the foot slides on the ground at `speed` (m/s) for 0.2 s
        slid = feet.copy()
        slid[foot, 0] += speed * DT * k
        u = run.inputs(m, slid)
        qd = u.joint_velocities.copy()
        qd[3 * foot : 3 * foot + 3] += np.array([speed, 0, 0]) @ m.R
        out = run.step(m, slid, _replace(u, joint_velocities=qd))
        worst_v = max(worst_v, np.linalg.norm(out.v[3:6]))
        worst_p = max(worst_p, np.linalg.norm(out.q[4:7] - before.q[4:7]))
    if speed >= 0.3:  # slower slides are taken up by the contact point's random walk (creep)
        assert out.status_value("slips") >= 1
    # m/s and m: the base stood still. A slide beyond the gate (≈ 4σ of the leg velocity) is left
    # out; a slower one weighs as one foot of four
    assert worst_v < (0.02 if speed >= 0.3 else 0.3 * speed), worst_v
    assert worst_p < (0.005 if speed >= 0.3 else 0.3 * speed * 0.2 + 0.002), worst_p


def test_inconsistent_kinematics_set_the_innovation_divergence_flag():
    run, m, _ = stand(
        0.5, 2, config=EstimatorConfig(slip_gate=1e12)
    )  # no slip gate: every row is used
    feet = standing_feet(m.p, m.R, 0.0)
    sign = np.array([1.0, 1.0, -1.0, -1.0])[:, None] * [
        0.3,
        0.0,
        0.0,
    ]  # front feet go forward, hind feet back
    for k in range(200):  # the legs disagree: no base motion explains them
        u = run.inputs(m, feet)
        out = run.step(
            m,
            feet,
            _replace(
                u,
                foot_positions=u.foot_positions + sign * DT * k,
                joint_velocities=u.joint_velocities + np.r_[sign.ravel(), np.zeros(6)],
            ),
        )
    assert out.status_value("diverged") == DIVERGED_INNOVATION
    assert out.status_value("gate_streak") >= EstimatorConfig().divergence_ticks


def test_a_long_flight_sets_the_covariance_divergence_flag():
    config = EstimatorConfig(divergence_velocity_sigma=0.1)
    run, m, _ = stand(0.5, 2, config=config)
    air = np.full((4, 3), np.nan)
    p, v = m.p.copy(), np.zeros(3)
    flags = []
    for _ in range(int(10.0 / DT)):
        p, v = p + v * DT + 0.5 * G * DT**2, v + G * DT
        out = run.step(Motion(m.R, p.copy(), v.copy()), air)
        flags.append(out.status_value("diverged"))
    assert flags[0] == 0 and flags[-1] == DIVERGED_COVARIANCE


def test_unobservable_x_y_yaw_covariance_stays_bounded():
    config = EstimatorConfig(max_xy_sigma=0.02, max_yaw_sigma=np.radians(0.05))
    run, m, outs = stand(4.0, 4, config=config, every=100)
    for _, o in outs:
        d = o.covariance_diagonal
        assert d[ERROR.slice("p")][:2].max() <= 0.02**2 * (1 + 1e-9)
        assert d[ERROR.slice("theta")][2] <= np.radians(0.05) ** 2 * (1 + 1e-9)
    P = run.memory[33 : 33 + 27 * 27].reshape(27, 27)
    assert np.linalg.eigvalsh(P).min() > -1e-12  # still a covariance
    assert np.linalg.norm(outs[-1][1].q[4:7] - m.p) < 0.01


def test_status_layout():
    assert STATUS.names[-1] == "diverged" and STATUS.size == 10


def test_stance_needs_the_schedule_and_the_force_and_four_feet_share_the_weight():
    config = EstimatorConfig(robot_weight=350.0)
    run, m, _ = stand(0.1, 1, config=config)
    feet = standing_feet(m.p, m.R, 0.0)
    u = run.inputs(m, feet)
    _, out = run.est.step(
        run.memory, _replace(u, foot_force_z=np.full(4, 60.0))
    )  # ≥ ½·350/4 = 44 N
    assert out.status_value("feet_in_stance") == 4
    two = np.array([1.0, 0.0, 0.0, 1.0])
    _, out = run.est.step(
        run.memory, _replace(u, contact_schedule=two, foot_force_z=60.0 * two)
    )  # < 82 N
    assert out.status_value("feet_in_stance") == 0
    _, out = run.est.step(
        run.memory, _replace(u, contact_schedule=two, foot_force_z=np.full(4, 120.0))
    )
    assert out.status_value("feet_in_stance") == 2  # scheduled and loaded; the others are uncertain
