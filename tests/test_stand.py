"""`stand`: the robot stands for 10 s under the 400 Hz joint PD + gravity compensation."""

from __future__ import annotations

import json

import numpy as np


def test_stand_holds_height_and_attitude(stand_run):
    m = stand_run.metrics
    assert m["sim_time_s"] >= 10.0 - 1e-9
    assert m["max_base_height_drift_m"] < 0.01
    assert m["max_roll_rad"] < 0.02 and m["max_pitch_rad"] < 0.02
    assert m["max_torque_ratio"] <= 1.0 and m["torque_limit_violations"] == 0
    assert m["nan_count"] == 0 and m["fell"] is False and m["joint_limit_violations"] == 0


def test_metrics_json_is_flat_with_the_required_keys(stand_run):
    data = json.loads((stand_run.out_dir / "metrics.json").read_text())
    for key in ("sim_time_s", "wall_time_s", "real_time_factor", "base_position_final",
                "max_base_height_drift_m", "max_torque_ratio", "nan_count", "fell"):
        assert key in data
    assert all(not isinstance(v, dict) for v in data.values())
    assert len(data["base_position_final"]) == 3


def test_controller_runs_at_400_hz_and_holds_torques(stand_run):
    built, sim = stand_run.built, stand_run.simulator
    log = built.torque_log.FindLog(sim.get_context())
    t = log.sample_times()
    assert np.allclose(np.diff(t), 1 / 400)
    # The controller output is a zero-order hold: constant between its 2.5 ms updates.
    ctx = sim.get_context()
    controller_ctx = built.controller.GetMyContextFromRoot(ctx)
    held = built.controller.GetOutputPort("actuation").Eval(controller_ctx)
    assert np.allclose(held, log.data()[:, -1])
    assert built.controller.GetOutputPort("faults").Eval(controller_ctx)[0] == 0


def test_feet_stay_put(stand_run):
    built, sim = stand_run.built, stand_run.simulator
    plant = built.station.plant
    ctx = plant.GetMyContextFromRoot(sim.get_context())
    model = built.station.model
    for foot in model.foot_frames.values():
        p = plant.GetFrameByName(foot).CalcPoseInWorld(ctx).translation()
        nominal = plant.GetFrameByName(foot).CalcPoseInWorld(plant.CreateDefaultContext()).translation()
        assert np.linalg.norm(p[:2] - nominal[:2]) < 0.01
