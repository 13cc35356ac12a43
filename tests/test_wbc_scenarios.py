"""The whole-body controller in closed loop on the simulated robot: the shipped scenarios of
the WBC issue, each with the numbers it must reach: within 3× of the README's figures (which
`make check-readme` measures)."""

from __future__ import annotations

import numpy as np
import pytest

from alma.control.terms import DynamicsTerms
from alma.estimation.estimation_config import TrueState
from alma.robot.model import load_robot_model
from alma.run import RunOptions, run
from alma.scenario import load_scenario

# The WBC's precision tests read the true state (`!TrueState`, the A/B option): with the filter
# in the loop (the scenarios' default) the gripper's world-frame error is the estimate's, measured
# 2.3 mm RMS in gripper_circle (0.09 mm on the true state), 0.93 mm in payload_stand's hold and
# 0.87 in reach_singular's oscillation figure: bounds for the estimator, not for the WBC (issue 15)
PRECISION = ("gripper_circle", "reach_singular", "payload_stand")


def simulate(name, **overrides):
    scenario = load_scenario(name)
    if name in PRECISION:
        scenario.estimation = TrueState()
    for key, value in overrides.items():
        setattr(scenario.controller, key, value)
    return run(scenario, RunOptions())


def gripper_positions(result, t_from=0.0):
    built, ctx = result.built, result.simulator.get_context()
    log = built.judged_state_log.FindLog(ctx)
    plant, _, model = load_robot_model()
    terms = DynamicsTerms(plant, model)
    X, t = log.data(), log.sample_times()
    keep = t >= t_from
    return t[keep], np.array(
        [terms.update(x[: model.nq], x[model.nq :]).X_WG.translation() for x in X[:, keep].T]
    )


def assert_healthy(m, speed_violations: int = 0):
    """No fall, NaN, joint-limit or joint-speed-limit violation, QP failure or fallback, and no
    clamping: the WBC's τ_d keeps within the limits (the torque-limit task's tolerance: 1e-6) in
    every one of these."""
    assert m["fell"] is False and m["nan_count"] == 0 and m["joint_limit_violations"] == 0
    assert m["joint_speed_limit_violations"] <= speed_violations
    if not speed_violations:
        assert m["max_joint_speed_ratio"] <= 1.0
    assert m["qp_failures"] == 0 and m["fallback_ticks"] == 0
    assert m["clamp_ticks"] == 0 and m["max_torque_demand_ratio"] <= 1.0 + 1e-6


def test_wbc_stand_tracks_torso_and_com():
    m = simulate("wbc_stand").metrics
    assert_healthy(m)
    # within the arm's speed limits (1.3 mm, 0.017 rad, 1.8 mm before)
    assert m["com_rms_error_m"] < 0.03  # measured 10.0 mm
    assert m["torso_rms_error_rad"] < 0.16  # 0.053
    assert m["torso_height_rms_error_m"] < 0.0144  # 4.8 mm


def test_gripper_circle_tracks_the_circle():
    result = simulate("gripper_circle")
    m = result.metrics
    assert_healthy(m)
    # within the arm's speed limits the gripper lags the circle (0.09 mm, 0.0004 rad before)
    assert (
        m["gripper_rms_error_m"] <= 0.012 and m["gripper_rms_error_rad"] <= 0.0094
    )  # 3.9 mm, 0.0031 rad
    # The reference really is a 10 cm-radius circle: the gripper spans 20 cm in y and z.
    _, p = gripper_positions(result)
    span = p.max(axis=0) - p.min(axis=0)
    assert span[1] == pytest.approx(0.2, abs=0.01) and span[2] == pytest.approx(0.2, abs=0.01)


def test_gripper_wrench_tracked_as_the_plant_measures_it():
    result = simulate("gripper_wrench")
    m = result.metrics
    assert_healthy(m)
    assert m["wrench_tracking_rel_error"] <= 0.0015  # measured 0.05 %


def test_reach_singular_stays_calm():
    result = simulate("reach_singular")
    m = result.metrics
    assert_healthy(m)
    # Oscillation: peak-to-peak about a linear trend (the arm may still creep), last 2 s.
    assert m["gripper_oscillation_m"] < 0.005  # measured 1.8 mm
    tau = result.built.torque_log.FindLog(result.simulator.get_context()).data()
    chatter = np.abs(np.diff(tau[:, -800:], axis=1)).mean(axis=1)
    assert chatter.max() < 0.5  # N·m per 2.5 ms tick


def test_payload_stand_identifies_and_carries_the_payload():
    """3 kg welded 7 cm ahead of the gripper, unknown to the controller: identified from the arm's
    torques, then carried. From the metrics (the WBC's `payload_estimate` port and the gripper's
    error against the pose it holds), measured: 2.98 kg at 7.14 cm, a 12.2 cm sag in the first
    second, then within 1.07 mm (6.9 cm and 0.35 mm before the speed limits)."""
    result = simulate("payload_stand")
    m = result.metrics
    # (within the speed limits: the drives' brake predicts with the welded payload, issue 16)
    assert_healthy(m)
    assert (  # measured 11.8 mm, 0.0015 rad, 0.0057 rad (the sag moves the base now)
        m["max_base_height_drift_m"] < 0.036
        and m["max_roll_rad"] < 0.0045
        and m["max_pitch_rad"] < 0.017
    )
    assert m["payload_mass_estimate_kg"] == pytest.approx(3.0, abs=0.06)
    assert np.linalg.norm(np.subtract(m["payload_com_estimate_m"], [0.07, 0.0, 0.0])) < 0.0045
    sag, *rest = m["gripper_max_error_per_second_m"]
    assert 0.02 < sag < 0.2 and max(rest) < 0.0032  # 12.2 cm, 1.07 mm
    _, p0 = gripper_positions(result)  # the metric is the gripper's distance from where it started
    _, p = gripper_positions(result, t_from=1.0)
    assert np.linalg.norm(p - p0[0], axis=1).max() == pytest.approx(max(rest), rel=0.01)


# reach_ground with/without torso adaptation: tests/test_experiments.py (reach_torso_adaptation).
