"""Every LeafSystem keeps its mutable state in its Context (Drake's rule, `systems/framework/
state.h`): two Contexts of one diagram, stepped interleaved, each give exactly what one gives
alone. A system that kept a runtime in a Python attribute (a planner's schedule, a cache keyed
on time, an observer's memory) would mix the two runs and fail this."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from alma.diagram import build
from alma.scenario import load_scenario
from alma.station.sim.grasp import GraspMonitor

DURATION = {"trot": 0.6, "door": 0.6, "payload_human": 0.6}
CHUNK = 0.05  # s of simulated time per turn


def _simulator(scenario, built):
    sim = Simulator(built.diagram, built.diagram.CreateDefaultContext())
    ApplySimulatorConfig(scenario.simulator, sim)
    if built.monitors:  # a Simulator monitor belongs to one simulation: one per simulator
        GraspMonitor(built.station.plant, built.station.grasps).attach(sim)
    sim.Initialize()
    return sim


def _logs(built, sim) -> dict[str, np.ndarray]:
    ctx = sim.get_context()
    sinks = {"state": built.state_log, "torque": built.torque_log, **built.logs}
    return {name: sink.FindLog(ctx).data().copy() for name, sink in sinks.items()}


@pytest.mark.parametrize("name", sorted(DURATION))
def test_two_contexts_stepped_interleaved_each_give_what_one_gives_alone(name):
    scenario = load_scenario(name)
    built = build(scenario)
    duration = DURATION[name]
    alone = _simulator(scenario, built)
    alone.AdvanceTo(duration)
    expected = _logs(built, alone)
    a, b = _simulator(scenario, built), _simulator(scenario, built)
    t = 0.0
    while t < duration - 1e-12:
        t = min(duration, t + CHUNK)
        a.AdvanceTo(t)
        b.AdvanceTo(t - CHUNK / 2 if t < duration else t)  # out of phase with `a`
    b.AdvanceTo(duration)
    for sim in (a, b):
        got = _logs(built, sim)
        assert got.keys() == expected.keys()
        for key in expected:
            assert got[key].shape == expected[key].shape, key
            assert np.array_equal(got[key], expected[key], equal_nan=True), key
