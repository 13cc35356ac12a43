"""`stand`: the robot stands for 10 s under the 400 Hz joint PD + gravity compensation."""

from __future__ import annotations

import json

import numpy as np


def test_stand_holds_height_and_attitude(stand_run):
    m = stand_run.metrics
    assert m["sim_time_s"] >= 10.0 - 1e-9
    assert m["max_base_height_drift_m"] < 0.01
    assert (
        m["max_roll_rad"] < 0.003 and m["max_pitch_rad"] < 0.003
    )  # (README: tilt 1.2 mrad, drift 5.1 mm)
    # the joint PD never needs more than its drives give (measured: 0.74 of a limit, at the drop)
    assert m["clamp_ticks"] == 0 and m["max_torque_demand_ratio"] < 0.9
    assert m["max_applied_torque_ratio"] <= 1.0 and m["metrics_state"] == "true"
    assert m["nan_count"] == 0 and m["fell"] is False and m["joint_limit_violations"] == 0


def test_metrics_json_is_flat_with_the_required_keys(stand_run):
    data = json.loads((stand_run.out_dir / "metrics.json").read_text())
    for key in (
        "sim_time_s",
        "wall_time_s",
        "real_time_factor",
        "base_position_final",
        "max_base_height_drift_m",
        "max_torque_demand_ratio",
        "clamp_ticks",
        "clamped_joint_ticks",
        "max_applied_torque_ratio",
        "nan_count",
        "fell",
    ):
        assert key in data
    assert all(not isinstance(v, dict) for v in data.values())
    assert len(data["base_position_final"]) == 3


def test_the_actuation_input_is_the_controllers_400_hz_zero_order_hold():
    """On the station's `actuation` input, sampled at every simulator step (the plant's 1 ms steps
    and the controller's 2.5 ms ticks): τ changes at every controller tick and nowhere else."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import EventStatus

    from alma.diagram import build
    from alma.scenario import load_scenario
    from alma.station import ports

    built = build(load_scenario("stand"))
    station = built.station.diagram
    sim = Simulator(built.diagram)
    seen = []

    def monitor(root):
        tau = station.GetInputPort(ports.ACTUATION).Eval(station.GetMyContextFromRoot(root))
        seen.append((root.get_time(), tau))
        return EventStatus.Succeeded()

    sim.set_monitor(monitor)
    sim.AdvanceTo(0.2)
    t = np.array([s[0] for s in seen])
    tau = np.array([s[1] for s in seen])
    period = 1 / 400
    ticks = np.floor(
        t / period + 1e-9
    )  # the monitor at a tick's instant runs before the tick's update
    ticks[np.isclose(t / period, np.round(t / period))] -= 1
    changed = np.any(tau[1:] != tau[:-1], axis=1)
    new_tick = ticks[1:] != ticks[:-1]
    assert np.array_equal(changed, new_tick)  # a new τ at every tick, and held in between
    assert (
        new_tick.sum() >= 0.2 / period - 2 and len(t) > 0.2 / 0.001
    )  # every tick and every plant step
    faults = built.controller.GetOutputPort("faults").Eval(
        built.controller.GetMyContextFromRoot(sim.get_context())
    )
    assert faults[0] == 0


def test_feet_stay_put(stand_run):
    built, sim = stand_run.built, stand_run.simulator
    plant = built.station.plant
    ctx = plant.GetMyContextFromRoot(sim.get_context())
    model = built.station.model
    for foot in model.foot_frames.values():
        p = plant.GetFrameByName(foot).CalcPoseInWorld(ctx).translation()
        nominal = (
            plant.GetFrameByName(foot).CalcPoseInWorld(plant.CreateDefaultContext()).translation()
        )
        assert np.linalg.norm(p[:2] - nominal[:2]) < 0.01
