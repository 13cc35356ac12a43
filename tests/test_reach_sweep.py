"""The reach sweep's targets: on the ground circle around the robot, at their azimuths."""

from __future__ import annotations

import math

import numpy as np
import pytest

from experiments.reach_sweep import HOLD_S, MOVE_S, initial_gripper_and_base, target_scenario


@pytest.mark.parametrize("azimuth", [0, 45, 90, 135, 180, 225, 270, 315])
def test_each_target_lies_on_the_circle_at_its_azimuth(azimuth):
    s = target_scenario(azimuth, radius=0.95, height=0.05)
    p_G, p_B = initial_gripper_and_base()
    start, arrive, leave = s.references.gripper_waypoints
    target = p_G + np.asarray(arrive.xyz)
    assert arrive.xyz == leave.xyz and start.xyz == [0.0, 0.0, 0.0]
    assert (arrive.t, leave.t, s.duration) == (MOVE_S, MOVE_S + HOLD_S, MOVE_S + HOLD_S)
    assert target[2] == pytest.approx(0.05, abs=1e-12)
    assert math.hypot(*(target - p_B)[:2]) == pytest.approx(0.95, abs=1e-12)
    heading = math.degrees(math.atan2(*(target - p_B)[1::-1]))
    assert (heading - azimuth + 180) % 360 - 180 == pytest.approx(0.0, abs=1e-9)
    assert arrive.rpy_deg == [0.0, 90.0, float(azimuth)]  # pointing down, turned with the azimuth


def _fake_measure(reach_with: float, reach_without: float, fall_beyond: float = 9.0):
    """A robot whose gripper ends `radius − reach` short of a target (0 within reach)."""

    def measure(azimuth, run, radius, height):
        reach = reach_with if run == "with_adaptation" else reach_without
        return max(0.0, radius - reach), radius > fall_beyond

    return measure


def test_reach_radius_bisects_to_the_farthest_reached_target_and_measures_the_gain_there():
    from experiments.reach_sweep import REACHED_M, reach_radius

    seen = []
    row = reach_radius(45, 0.8, 1.4, 4, 0.05, _fake_measure(1.1, 0.9), log=seen.append)
    # reached: radius ≤ 1.1 + REACHED_M; the bisection's resolution is 0.6 / 2⁴
    assert 1.1 + REACHED_M - 0.6 / 16 <= row["reach_radius_m"] <= 1.1 + REACHED_M
    r = row["reach_radius_m"]
    assert row["reach_gain_m"] == pytest.approx((r - 0.9) - max(0.0, r - 1.1))
    assert [x["run"] for x in seen] == ["with_adaptation"] * 4 + ["without_adaptation"]
    assert all(x["azimuth_deg"] == 45 for x in seen)


def test_reach_radius_says_why_when_no_target_is_reached():
    from experiments.reach_sweep import reach_radius

    row = reach_radius(180, 1.0, 1.4, 2, 0.05, _fake_measure(0.7, 0.6))
    assert row["reach_gain_m"] is None and "30 cm short" in row["why_not"]
    row = reach_radius(180, 1.0, 1.4, 2, 0.05, _fake_measure(1.5, 0.6, fall_beyond=0.9))
    assert row["reach_gain_m"] is None and "fell" in row["why_not"]
    assert [x["radius_m"] for x in row["runs"]] == [1.2, 1.1, 1.0]  # both halvings, then lo


def test_a_partial_sweep_is_summarized_from_its_runs(tmp_path):
    import json

    from experiments.reach_sweep import arm_geometry, sweep_from_runs

    runs = [
        (0, "with_adaptation", 0.9, 0.01, False),
        (0, "with_adaptation", 1.0, 0.02, False),
        (0, "without_adaptation", 1.0, 0.19, False),
        (180, "with_adaptation", 0.9, 0.8, False),
        (180, "with_adaptation", 0.7, 0.5, True),
    ]
    path = tmp_path / "runs.jsonl"
    keys = ("azimuth_deg", "run", "radius_m", "distance_m", "fell")
    path.write_text("".join(json.dumps(dict(zip(keys, r))) + "\n" for r in runs))
    front, behind = sweep_from_runs(path, 0.05)
    assert front["reach_radius_m"] == 1.0 and front["reach_gain_m"] == pytest.approx(0.17)
    assert behind["reach_gain_m"] is None and "0.7 m: the robot fell" in behind["why_not"]
    _, arm = arm_geometry()
    assert behind["arm_stretched_m"] == arm.reach  # behind: out of reach (the nominal shoulder)
    assert behind["wrist_to_shoulder_m"] > arm.reach + 0.2


def test_reach_sweep_bisection_short(tmp_path):
    """The front azimuth, one halving of [0.9, 1.1] m: the 1.0 m target is reached with the
    adaptation task (2.1 cm) and the task gains there (+11.1 cm within the speed limits)."""
    import json

    from experiments.reach_sweep import NAME, run_experiment

    m = run_experiment(tmp_path, short=True, bisect=[0.9, 1.1])
    (row,) = m["azimuths"]
    assert row["azimuth_deg"] == 0 and row["reach_radius_m"] == pytest.approx(1.0)
    assert row["distance_with_adaptation_m"] <= 0.05 and not row["without_fell"]
    assert row["reach_gain_m"] >= 0.08
    assert len((tmp_path / "runs.jsonl").read_text().splitlines()) == 2
    assert json.loads((tmp_path / "metrics.json").read_text())["reach_gain_per_azimuth_m"] == [
        row["reach_gain_m"]
    ]
    assert (tmp_path / f"{NAME}_bisection.png").stat().st_size > 20_000
