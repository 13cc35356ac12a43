"""The paper's experiments (experiments/*.py) with their metrics asserted. The default suite runs
each one's short form; `--run-slow` (make test-all) the full form.

Measured (full forms, see README; `make check-readme` reruns them; the state estimator in the
loop, `estimation: !Filter`, the default): fixed_gripper_trot torso 0.55 m / gripper 13.1 mm on
the true state (the reach governor on, within the speed limits); reach: the adaptation task
+15.1 cm over Table I's controller (the soft torso orientation weight instead falls within the
speed limits); payload_human: picked up, carried and put down (3.3 and 5 kg, see the README's
box section); door unlocked 2.0 s after the unlock began, 83° open, base 0.49 m past the door
plane, force estimate 11 %, door torque 2.0 %, angle estimate 0.03°; door_stuck in DOOR_STUCK,
standing.
The tests' bounds are within 3× of these."""

from __future__ import annotations

import json

import numpy as np
import pytest

PAPER_GRIPPER_M = 0.02  # the paper's bound on the gripper deviation (Sec. V-A)


def outputs_written(out, name, replays=("replay.html",)):
    metrics = json.loads((out / "metrics.json").read_text())
    png = out / f"{name}.png"
    assert (
        png.is_file()
        and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        and png.stat().st_size > 20_000
    )
    for replay in replays:
        html = (out / replay).read_text()
        assert "<html" in html.lower() and len(html) > 100_000
    return metrics


def healthy(m):
    assert m["fell"] is False
    assert m.get("qp_failures", 0) == 0 and m.get("fallback_ticks", 0) == 0


def test_fixed_gripper_trot_short(tmp_path):
    """The trot away (5.5 s): the torso travels ≥ 0.55 m, the gripper stays within the paper's
    2 cm (the reach governor stops the base before the arm stretches)."""
    from experiments.fixed_gripper_trot import run_experiment

    m = run_experiment(tmp_path, short=True)
    healthy(m)
    assert m["torso_travel_m"] >= 0.55
    assert m["gripper_max_deviation_m"] <= PAPER_GRIPPER_M
    assert m["reach_limited_s"] is not None and m["joint_speed_limit_violations"] == 0
    written = outputs_written(tmp_path, "fixed_gripper_trot")
    assert (
        written["paper_torso_travel_m"] == 0.55 and written["torso_travel_m"] == m["torso_travel_m"]
    )


@pytest.mark.slow
def test_fixed_gripper_trot_full(tmp_path):
    from experiments.fixed_gripper_trot import run_experiment

    m = run_experiment(tmp_path)
    healthy(m)
    assert m["torso_travel_m"] >= 0.55 and m["torso_path_length_m"] >= 1.1  # away and back
    # paper: ≤ 0.02 (24.3 mm within the speed limits before the reach governor)
    assert m["gripper_max_deviation_m"] <= PAPER_GRIPPER_M
    assert m["joint_speed_limit_violations"] == 0
    outputs_written(tmp_path, "fixed_gripper_trot")


def _stopped_short(row, commanded):
    """The base stopped where the arm ran out of reach, short of the commanded distance."""
    travelled = float(np.hypot(*row["base_final_displacement_m"]))
    return row["reach_limited_s"] is not None and travelled < commanded - 0.1


def test_fixed_gripper_directions_short(tmp_path):
    """Commanded 0.5 m backwards, the base stops ~0.3 m out, the gripper within 2 cm."""
    from experiments.fixed_gripper_directions import SHORT_DISTANCE, run_experiment

    m = run_experiment(tmp_path, short=True)
    healthy(m)
    (row,) = m["directions"]
    assert row["azimuth_deg"] == 180 and _stopped_short(row, SHORT_DISTANCE)
    assert m["gripper_max_deviation_m"] <= PAPER_GRIPPER_M
    assert row["reach_outer_clearance_min_m"] > -0.01
    outputs_written(tmp_path, "fixed_gripper_directions", replays=())


@pytest.mark.slow
def test_fixed_gripper_directions_full(tmp_path):
    """Commanded 1 m away in 8 directions: the gripper within 2 cm in every run, the base
    stopping where the arm runs out of reach."""
    from experiments.fixed_gripper_directions import AZIMUTHS, DISTANCE, run_experiment

    m = run_experiment(tmp_path)
    healthy(m)
    assert [r["azimuth_deg"] for r in m["directions"]] == list(AZIMUTHS)
    assert all(d <= PAPER_GRIPPER_M for d in m["deviation_per_azimuth_m"])
    assert all(_stopped_short(r, DISTANCE) for r in m["directions"])
    outputs_written(tmp_path, "fixed_gripper_directions", replays=())


def test_reach_torso_adaptation_short(tmp_path):
    """The front target only, with and without the adaptation task (nothing else differs: Table
    I's controller without it): the task gains reach (measured +11.2 cm within the speed limits,
    the filter in the loop; the paper: +15 cm)."""
    from experiments.reach_torso_adaptation import run_experiment

    m = run_experiment(tmp_path, short=True)
    healthy(m)
    assert len(m["distance_with_adaptation_m"]) == 1 and "distance_soft_torso_m" not in m
    assert 0.06 < m["reach_gain_m"] < 0.25
    outputs_written(
        tmp_path,
        "reach_torso_adaptation",
        ("replay_with_adaptation.html", "replay_without_adaptation.html"),
    )


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="issues 16/17, open: within the joint speed limits the `soft_torso` comparison run "
    "(no adaptation task, torso orientation weight 0.02) falls on the behind-beside target "
    "(with the filter in the loop); with/without adaptation gain +15.1 cm and stand",
)
def test_reach_torso_adaptation_full(tmp_path):
    from experiments.reach_torso_adaptation import run_experiment

    m = run_experiment(tmp_path)
    healthy(m)
    # measured within the speed limits, the filter in the loop: the adaptation task +15.1 cm
    # (+11.2 / +19.0 per target) over Table I's controller; the paper: +15 cm
    assert len(m["reach_gain_per_target_m"]) == 2 and min(m["reach_gain_per_target_m"]) > 0.06
    assert 0.12 < m["reach_gain_m"] < 0.3
    assert 0.07 < m["soft_torso_gain_m"] < 0.5 and min(m["soft_torso_gain_per_target_m"]) > 0.0


def test_payload_human_short(tmp_path):
    """3.3 kg, the first 10 s: picked up from the table with the human (not told the mass), lifted
    together, the robot carrying its share, walking where pulled."""
    from experiments.payload_human import run_experiment

    m = run_experiment(tmp_path, short=True)
    healthy(m)
    assert m["box_lifted"] is True and m["box_dropped"] is False
    assert m["grip_force_max_N"] < 120.0
    assert m["box_phase_LIFT_s"] < m["box_phase_CARRY_s"] < 10.0
    assert m["robot_weight_share"] >= 0.4  # from the estimated gripper force
    assert m["payload_mass_estimate_kg"] > 0.5  # identified (the robot is not told the mass)
    assert m["walking_time_s"] >= 1.0
    outputs_written(tmp_path, "payload_human")


@pytest.mark.slow
def test_payload_human_full(tmp_path):
    """3.3 and 5 kg: lifted, walked along the human's path, put down within 10 cm of the place
    position, never dropped, the robot carrying >= 40 % of the weight."""
    from experiments.payload_human import run_experiment

    m = run_experiment(tmp_path)
    for suffix in ("", "_5kg"):
        assert m[f"fell{suffix}"] is False and m[f"box_dropped{suffix}"] is False
        assert m[f"box_lifted{suffix}"] is True and m[f"box_delivered{suffix}"] is True
        assert m[f"delivery_error_m{suffix}"] <= 0.10
        assert m[f"robot_weight_share{suffix}"] >= 0.4
        assert m[f"distance_travelled_m{suffix}"] >= 1.2  # the path is 1.8 m
        assert m[f"human_path_tracking_error_m{suffix}"] <= 0.1
    assert m["box_mass_kg_5kg"] == 5.0


def test_door(tmp_path):
    """The whole push through the door (the short form is the experiment)."""
    from experiments.door import run_experiment

    m = run_experiment(tmp_path, short=True)
    healthy(m)
    assert m["door_angle_max_deg"] >= 70.0
    assert m["base_passed_door"] is True and m["base_past_door_plane_m"] >= 0.3
    assert m["gripper_force_rel_error"] <= 0.2  # the estimate (measured 11 %)
    assert m["door_torque_rel_error"] <= 0.045  # the door's truth vs the command (measured 2.0 %)
    assert m["door_angle_estimate_max_error_deg"] < 0.08  # measured 0.026°
    assert m["grasp_engaged_s"] < m["push_start_s"]  # the weld closed before force control started
    # the unlock: the planned wrench turned the handle past the latch, and the behaviour saw it
    # in its own estimates after the latch let go (measured 0.12 s after), then pushed
    assert m["unlock_start_s"] < m["door_latch_released_s"] < m["door_unlocked_s"]
    assert m["door_unlocked_s"] - m["door_latch_released_s"] < 0.5
    assert m["push_start_s"] == pytest.approx(m["door_unlocked_s"], abs=0.01)
    assert m["door_stuck"] is False
    outputs_written(tmp_path, "door")


def test_door_stuck(tmp_path):
    """A handle too stiff for the planned unlock wrench: DOOR_STUCK, the robot standing."""
    from experiments.door import run_experiment

    m = run_experiment(tmp_path, scenario_path="door_stuck")
    healthy(m)
    assert m["door_stuck"] is True and m["door_unlocked_s"] is None
    assert m["door_latch_released_s"] is None and m["handle_angle_max_deg"] < 10.0
    assert m["door_stuck_s"] == pytest.approx(m["unlock_start_s"] + 3.0, abs=0.01)
    # the gripper released the handle (the station's gripper_command opened the weld)
    assert m["gripper_opened_s"] == pytest.approx(m["door_stuck_s"], abs=0.01)
    assert m["push_start_s"] is None and m["door_angle_max_deg"] < 0.5
    assert m["base_past_door_plane_m"] < -1.0  # stood where it started (1.05 m before the door)
    outputs_written(tmp_path, "door")
