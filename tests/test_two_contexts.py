"""Every LeafSystem keeps its mutable state in its Context (Drake's rule, `systems/framework/
state.h`): two Contexts of one diagram, stepped interleaved, each give exactly what one gives
alone. A system that kept a runtime in a Python attribute (a planner's schedule, a cache keyed
on time, an observer's memory) would mix the two runs and fail this.

Run on `trot`, `door` and `payload_human`: the WBC (its memory, hold references and fallback
record), the planner (its runtime and its touchdown observer's state), the scripted references,
the manipulation blocks and the estimators all keep theirs there.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from alma.control.wbc_status import DIAGNOSTICS_TIMINGS, STATUS
from alma.diagram import build
from alma.scenario import load_scenario
from alma.station.sim.grasp import GraspMonitor

DURATION = {"trot": 0.4, "door": 0.4, "payload_human": 0.4}
CHUNK = 0.05  # s of simulated time per turn


def _simulator(scenario, built):
    sim = Simulator(built.diagram, built.diagram.CreateDefaultContext())
    ApplySimulatorConfig(scenario.simulator, sim)
    if built.monitors:  # a Simulator monitor belongs to one simulation: one per simulator
        GraspMonitor(built.station.plant, built.station.grasps).attach(sim)
    sim.Initialize()
    return sim


# Wall-clock timings in logged vectors (not a function of the simulation): the WBC's `status`
# row 1, its solve time, and the `diagnostics` timings (`wbc_status`).
TIMINGS = {"status": [STATUS["solve_time_s"]], "diagnostics": list(DIAGNOSTICS_TIMINGS)}


def _logs(built, sim) -> dict[str, np.ndarray]:
    ctx = sim.get_context()
    sinks = {"state": built.state_log, "torque": built.torque_log, **built.logs}
    out = {name: sink.FindLog(ctx).data().copy() for name, sink in sinks.items()}
    for name, row in TIMINGS.items():
        if name in out:
            out[name][row] = 0.0
    return out


_ALONE: dict[str, dict] = {}


def _check(name):
    scenario = load_scenario(name)
    built = build(scenario)
    duration = DURATION[name]
    if name not in _ALONE:  # one Context alone
        alone = _simulator(scenario, built)
        alone.AdvanceTo(round(duration / CHUNK) * CHUNK)
        _ALONE[name] = _logs(built, alone)
    expected = _ALONE[name]
    a, b = _simulator(scenario, built), _simulator(scenario, built)
    turns = round(duration / CHUNK)
    for k in range(1, turns + 1):  # times k·CHUNK computed, not accumulated
        a.AdvanceTo(k * CHUNK)
        b.AdvanceTo((k - 0.5) * CHUNK)  # out of phase with `a`
    b.AdvanceTo(turns * CHUNK)
    for sim in (a, b):
        got = _logs(built, sim)
        assert got.keys() == expected.keys()
        for key in expected:
            assert got[key].shape == expected[key].shape, key
            assert np.array_equal(got[key], expected[key], equal_nan=True), key


@pytest.mark.parametrize("name", sorted(DURATION))
def test_two_contexts_stepped_interleaved_each_give_what_one_gives_alone(name):
    _check(name)
