"""Torque limits are judged on the torque the controller demanded, before its clamp: the checks
the scenario tests make (`clamp_ticks == 0`, `max_torque_demand_ratio <= 1`) fail when a
controller needs more than its drives give, which the clamped torques alone never show."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from alma.campaign.runner import judge
from alma.control.references import hold_references
from alma.control.wbc import STATUS_FALLBACK
from alma.control.wbc_config import Wbc
from alma.control.wbc_stateful import StatefulWholeBodyControl
from alma.metrics.state import torque_metrics
from alma.robot.model import RobotModel, load_robot_model


@pytest.fixture
def weak_drives(monkeypatch):
    """`weak_drives(f)`: every RobotModel built from then on (the controllers', the station's:
    the metrics judge against the station's) has drives giving the fraction f of their torque."""

    def make(fraction):
        original = RobotModel.from_plant.__func__

        def weak(cls, plant, instance, urdf):
            m = original(cls, plant, instance, urdf)
            return dataclasses.replace(m, effort_limit=fraction * m.effort_limit)

        load_robot_model.cache_clear()
        monkeypatch.setattr(RobotModel, "from_plant", classmethod(weak))

    yield make
    monkeypatch.undo()
    load_robot_model.cache_clear()


@pytest.mark.parametrize(
    "scenario, fraction, clamped, demand",
    [("stand", 0.2, 190, 2.0), ("wbc_stand", 0.04, 90, 2.0)],
)
def test_a_controller_demanding_more_than_its_drives_give_fails_the_torque_checks(
    weak_drives, scenario, fraction, clamped, demand
):
    """The joint PD and the WBC on drives too weak to stand (0.5 s): both clamp, the applied
    torques stay within the limits (as always), the demand does not, and the campaign judges it.
    (Measured: stand at 20 % clamps 195 of 200 ticks, demand 2.4× the limit; the WBC at 20 %
    stands on its limits; at 10 % its top level is infeasible for 2 ticks only (the ladder's
    rung a: its minimum-violation solution, 1.26×, then it stands), at 4 % on every tick of the
    100, demanding 200×, and it falls.)"""
    from alma.run import RunOptions, run
    from alma.scenario import load_scenario

    weak_drives(fraction)
    m = run(load_scenario(scenario), RunOptions(duration=0.5)).metrics
    assert m["max_applied_torque_ratio"] <= 1.0 + 1e-9 and m["applied_torque_limit_violations"] == 0
    assert m["max_torque_demand_ratio"] > demand
    assert m["clamp_ticks"] >= clamped and m["clamped_joint_ticks"] > m["clamp_ticks"]
    assert m["clamp_longest_ticks"] >= clamped
    assert "torque limits" in judge(scenario, m)


def test_the_wbc_reports_its_demand_before_the_clamp(robot):
    """Without the torque-limit task and with the clamp off, the applied τ exceeds the limits too:
    the applied-torque check fails as well."""
    plant, _, model = robot
    low = dataclasses.replace(model, effort_limit=0.1 * model.effort_limit)
    levels = [[n for n in level if n != "torque_limits"] for level in Wbc().levels]
    q, u = model.q_nominal.copy(), np.zeros(model.nv)
    for clamp in (True, False):
        core = StatefulWholeBodyControl(plant, low, Wbc(levels=levels, torque_clamp=clamp))
        out = core.step(q, u, hold_references(core.terms.update(q, u), model.legs))
        assert out.status != STATUS_FALLBACK
        over = np.abs(out.tau_demand) > low.effort_limit
        assert over.any() and out.clamped == over.sum()
        m = torque_metrics(low, out.tau[:, None], out.tau_demand[:, None])
        assert m["clamp_ticks"] == 1 and m["clamped_joint_ticks"] == over.sum()
        assert m["max_torque_demand_ratio"] == pytest.approx(
            np.max(np.abs(out.tau_demand) / low.effort_limit)
        )
        assert (m["applied_torque_limit_violations"] > 0) == (not clamp)
        assert (
            np.array_equal(out.tau, np.clip(out.tau_demand, -low.effort_limit, low.effort_limit))
            == clamp
        )


def test_the_fallback_reports_its_demand_too(robot):
    """The posture-holding fallback (here: a non-finite reference) clamps like τ_d, and says so."""
    plant, _, model = robot
    low = dataclasses.replace(model, effort_limit=0.05 * model.effort_limit)
    core = StatefulWholeBodyControl(plant, low, Wbc())
    q, u = model.q_nominal.copy(), np.zeros(model.nv)
    refs = hold_references(core.terms.update(q, u), model.legs)
    refs.com.p = np.full(3, np.nan)
    out = core.step(q, u, refs)
    assert out.status == STATUS_FALLBACK and "bad reference" in out.message
    assert np.all(np.abs(out.tau) <= low.effort_limit) and out.clamped > 0
    assert np.count_nonzero(np.abs(out.tau_demand) > low.effort_limit) == out.clamped


def test_torque_metrics_count_ticks_joints_and_the_longest_clamp(robot):
    _, _, model = robot
    limit = model.effort_limit[:, None]
    demand = np.zeros((model.n_joints, 10))
    demand[0, [1, 2, 3, 7]] = 1.5 * limit[0, 0]
    demand[5, [2, 7]] = -1.1 * limit[5, 0]
    demand[3, 5] = limit[3, 0] * (
        1 + 1e-7
    )  # on the limit within the solver's tolerance: not clamped
    applied = np.clip(demand, -limit, limit)
    m = torque_metrics(model, applied, demand)
    assert m == {
        "max_torque_demand_ratio": pytest.approx(1.5),
        "clamp_ticks": 4,
        "clamped_joint_ticks": 6,
        "clamp_longest_ticks": 3,
        "max_applied_torque_ratio": pytest.approx(1.0),
        "applied_torque_limit_violations": 0,
    }
    # a controller that does not clamp: what it applies is over (the one within 1e-6 too: the drive gets it)
    assert torque_metrics(model, demand)["applied_torque_limit_violations"] == 7
