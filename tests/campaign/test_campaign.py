"""The robustness campaign: trial drawing, application to scenarios, judging, both runners."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from alma.campaign.apply import PAYLOAD_NAME, trial_scenario
from alma.campaign.report import summarize, write_report
from alma.campaign.runner import CLAMP_LASTING_TICKS, TrialResult, judge, run_local, run_ray
from alma.campaign.trials import Envelope, draw_trial, draw_trials


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(0, 10_000))
def test_trials_are_reproducible_independent_and_inside_the_ranges(seed, index):
    env = Envelope()
    t = draw_trial(seed, index, ["trot", "stand"], env)
    assert t == draw_trial(seed, index, ["trot", "stand"], env)  # (seed, i) alone fixes trial i
    assert t.scenario == ["trot", "stand"][index % 2]
    assert env.friction.lo <= t.friction <= env.friction.hi
    assert env.payload_kg.lo <= t.payload_kg <= env.payload_kg.hi
    assert env.push_impulse_ns.lo <= t.push_impulse_ns <= env.push_impulse_ns.hi
    assert t.latency_ticks in env.latency_ticks and 0 <= t.push_direction_deg < 360
    assert env.base_position_noise.lo <= t.base_position_noise <= env.base_position_noise.hi
    assert env.imu_noise_scale.lo <= t.imu_noise_scale <= env.imu_noise_scale.hi
    assert env.imu_bias_scale.lo <= t.imu_bias_scale <= env.imu_bias_scale.hi
    assert t.nominal(env) == (
        t.friction >= 0.5
        and t.payload_kg <= 2.5
        and t.push_impulse_ns <= 0.8 * env.push_margin_ns(t.push_direction_deg, t.push_phase)
    )  # (latency, mass errors, noise and the estimator: nominal as drawn)


def test_the_base_position_noise_is_drawn_last_and_leaves_the_other_draws_as_they_were():
    """The acceptance campaign's trials (docs/campaign, drawn before the base position noise
    was) are drawn again exactly, plus the new draw."""
    from pathlib import Path

    data = json.loads((Path(__file__).parents[2] / "docs/campaign/campaign.json").read_text())
    scenarios = data["meta"]["scenarios"]
    for stored in data["trials"][:20]:
        t = draw_trial(
            data["meta"]["seed"], stored["trial"]["index"], scenarios, Envelope()
        ).to_dict()
        imu = [t.pop(k) for k in ("imu_noise_scale", "imu_bias_scale", "imu_seed")]
        t.pop("push_phase"), t.pop("estimator_in_loop")  # (facts of the scenario, not draws)
        assert t.pop("base_position_noise") > 0 and t == stored["trial"] and min(imu) > 0


def test_the_nth_trial_does_not_depend_on_the_campaign_size():
    env = Envelope()
    assert draw_trials(7, 5, ["stand"], env)[3] == draw_trials(7, 50, ["stand"], env)[3]
    with pytest.raises(ValueError, match="scenario"):
        draw_trial(0, 0, [], env)


def test_a_trial_scenario_carries_every_perturbation():
    t = draw_trial(3, 1, ["payload_stand"], Envelope())
    s = trial_scenario(t, duration=5.0)
    assert s.ground_friction == t.friction and s.duration == 5.0
    payload = [o for o in s.scene_objects if o.name == PAYLOAD_NAME]
    assert (
        len(payload) == 1
        and payload[0].mass_kg == pytest.approx(t.payload_kg)
        and payload[0].attach == "gripper"
    )
    push = s.pushes[-1]
    assert math.hypot(*push.force[:2]) * push.duration == pytest.approx(t.push_impulse_ns)
    assert math.degrees(math.atan2(push.force[1], push.force[0])) % 360 == pytest.approx(
        t.push_direction_deg
    )
    assert s.sensing.latency_ticks == t.latency_ticks and s.sensing.torque_noise == t.torque_noise
    assert s.sensing.base_position_noise == t.base_position_noise > 0
    assert (
        s.controller.model_mass_error == t.mass_error
        and s.controller.model_mass_seed == t.mass_seed
    )
    assert not s.outputs.record


def test_a_trial_draws_the_imu_the_filter_reads():
    """With the state estimator in the loop, the trial's IMU noise and bias levels and its draw
    reach the sim's IMU model (`Filter.imu_spec`); the falls are judged on the true state."""
    from alma.estimation.estimation_config import Filter

    t = draw_trial(5, 2, ["trot"], Envelope())
    s = trial_scenario(t)
    assert isinstance(s.estimation, Filter)
    assert (s.estimation.imu_noise_scale, s.estimation.imu_bias_scale, s.estimation.seed) == (
        t.imu_noise_scale,
        t.imu_bias_scale,
        t.imu_seed,
    )
    spec, base = s.estimation.imu_spec(), Filter().imu_spec()
    assert spec.gyro_noise_density == pytest.approx(t.imu_noise_scale * base.gyro_noise_density)
    assert spec.accel_turn_on_bias == pytest.approx(t.imu_bias_scale * base.accel_turn_on_bias)
    draws = {
        (x.imu_noise_scale, x.imu_bias_scale) for x in draw_trials(5, 20, ["trot"], Envelope())
    }
    assert len(draws) == 20  # every trial its own IMU


def test_a_carried_object_takes_the_trial_payload_as_its_mass():
    """payload_human carries a box: the trial's payload is the box's mass, not a second load."""
    t = draw_trial(3, 1, ["payload_human"], Envelope())
    s = trial_scenario(t)
    assert not [o for o in s.scene_objects if o.name == PAYLOAD_NAME]
    box = [o for o in s.scene_objects if o.grasp and o.attach == "free"]
    assert len(box) == 1 and box[0].mass_kg == pytest.approx(t.payload_kg)


def test_judging_and_the_summary():
    assert judge("trot", {"fell": False, "nan_count": 0}) == []
    assert judge("trot", {"fell": True, "clamp_longest_ticks": CLAMP_LASTING_TICKS}) == [
        "fell",
        "torque limits",
    ]
    assert (
        judge("trot", {"clamp_ticks": 40, "clamp_longest_ticks": CLAMP_LASTING_TICKS - 1}) == []
    )  # brief ones
    assert judge("trot", {"applied_torque_limit_violations": 1}) == ["torque limits"]
    assert judge("trot", {"joint_speed_limit_violations": 1}) == ["speed limits"]
    assert judge("trot", {"joint_speed_limit_violations": 0, "fallback_ticks": 2}) == ["fallback"]
    assert judge("door", {"door_angle_max_deg": 40.0}) == ["door not opened"]
    assert judge("door", {"door_angle_max_deg": 40.0}, full_length=False) == []  # a shortened trial
    env = Envelope()
    trials = draw_trials(0, 4, ["stand"], env)
    results = [
        TrialResult(t.to_dict(), i % 2 == 0, [] if i % 2 == 0 else ["fell"])
        for i, t in enumerate(trials)
    ]
    s = summarize(results, env)
    assert s["all"] == {"trials": 4, "successes": 2, "success_rate": 0.5, "falls": 2}
    assert s["failure_reasons"] == {"fell": 2}
    assert s["nominal"]["trials"] + s["outside_nominal"]["trials"] == 4


def _check_report(tmp_path, results):
    assert len(results) == 2 and all(r.error == "" for r in results), [r.error for r in results]
    assert all(r.success for r in results), [r.reasons for r in results]
    assert all(r.metrics["sim_time_s"] == pytest.approx(0.25, abs=0.01) for r in results)
    summary = write_report(tmp_path, results, Envelope(), {"seed": 0, "scenarios": ["stand"]})
    data = json.loads((tmp_path / "campaign.json").read_text())
    assert data["summary"] == json.loads(json.dumps(summary)) and len(data["trials"]) == 2
    assert "| all: 2 | 2 |" in (tmp_path / "campaign.md").read_text()
    assert (tmp_path / "campaign_outcomes.png").stat().st_size > 1000


def _gentle_trials():
    # stand (joint PD) with small perturbations: both runners must return real, successful runs.
    # No latency: the stand's stiff joint PD does not stand it (one tick: 81 of 100 ticks clamped,
    # τ_d up to 3.4× its limits; two: 8×), which the torque check could not see on clamped torques.
    env = Envelope()
    env.payload_kg.hi = 1.0
    env.push_impulse_ns.hi = 2.0
    env.latency_ticks = [0]
    return draw_trials(11, 2, ["stand"], env)


def test_local_pool_runs_trials_in_worker_processes(tmp_path):
    _check_report(tmp_path, run_local(_gentle_trials(), duration=0.25, workers=2))


def test_ray_runs_the_same_trials_on_a_local_instance(tmp_path):
    _check_report(tmp_path, run_ray(_gentle_trials(), duration=0.25, address="local"))


def test_only_runs_the_campaigns_trials_of_those_scenarios(tmp_path):
    """`--only door` re-runs the door trials of a campaign: the same indices and draws."""
    from alma.cli import main

    out = tmp_path / "only"
    assert (
        main(
            [
                "campaign",
                "--scenarios",
                "stand",
                "trot",
                "--trials",
                "4",
                "--only",
                "stand",
                "--duration",
                "0.05",
                "--workers",
                "1",
                "--seed",
                "3",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    trials = [t["trial"] for t in json.loads((out / "campaign.json").read_text())["trials"]]
    assert [t["index"] for t in trials] == [0, 2] and {t["scenario"] for t in trials} == {"stand"}
    assert trials[1] == draw_trial(3, 2, ["stand", "trot"], Envelope()).to_dict()
    assert main(["campaign", "--scenarios", "stand", "--only", "door", "--out", str(out)]) == 2


def test_a_trials_model_errors_reach_every_controller_side_model(robot):
    """One perturbed model on the controller side: the WBC (whose M and h its payload
    identification's arm observer uses), the planner (its COM, its touchdown observer's M, h) and
    the contact-force estimator all carry the trial's per-body mass errors."""
    from alma.control.terms import DynamicsTerms
    from alma.diagram import build

    plant, _, model = robot
    built = build(trial_scenario(draw_trial(7, 3, ["door"], Envelope())))  # planner, estimator, WBC
    q, u = model.q_nominal, np.zeros(model.nv)
    models = [
        built.controller.terms,
        built.references._terms,
        built.manipulation.estimator._jac.terms,
    ]
    M = [terms.update(q, u).M.copy() for terms in models]
    assert all(np.array_equal(M[0], m) for m in M[1:])
    assert len({terms.mass for terms in models}) == 1 and models[0].mass != pytest.approx(
        model.total_mass, rel=1e-4
    )
    assert not np.allclose(M[0], DynamicsTerms(plant, model).update(q, u).M, rtol=1e-3)
