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
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem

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


# Workspaces, not state: written in full before every read within one call.
SCRATCH = {("DynamicsTerms", "_x")}  # the [q; u] it sets on its private plant context


def _leaf_systems(diagram, prefix=""):
    """(path, system) of every Python LeafSystem under `diagram`."""
    for system in diagram.GetSystems():
        name = prefix + system.get_name()
        if isinstance(system, Diagram):
            yield from _leaf_systems(system, name + "/")
        elif isinstance(system, LeafSystem) and hasattr(system, "__dict__"):
            yield name, system


def _fingerprint(value, seen: set, depth: int = 0):
    """A comparable picture of a Python value, down into plain objects (Drake objects by type:
    their state is Drake's to keep)."""
    if depth > 8:
        return "…"
    if isinstance(value, np.ndarray):
        return ("array", value.shape, value.tobytes())
    if value is None or isinstance(value, (bool, int, float, complex, str, bytes)):
        return value
    if isinstance(value, (list, tuple)):
        return tuple(_fingerprint(v, seen, depth + 1) for v in value)
    if isinstance(value, dict):
        return tuple(sorted((repr(k), _fingerprint(v, seen, depth + 1)) for k, v in value.items()))
    if isinstance(value, (set, frozenset)):
        return tuple(sorted(map(repr, value)))
    if type(value).__module__.startswith("pydrake") or id(value) in seen:
        return type(value).__name__
    seen.add(id(value))
    fields = getattr(value, "__dict__", None)
    if fields is None:
        return type(value).__name__
    kind = type(value).__name__
    return (
        kind,
        tuple(
            (k, _fingerprint(v, seen, depth + 1))
            for k, v in fields.items()
            if (kind, k) not in SCRATCH
        ),
    )


def _attributes(systems) -> dict[str, object]:
    return {
        f"{name}.{key}": _fingerprint(value, set())
        for name, system in systems
        for key, value in vars(system).items()
    }


def mutated_attributes(diagram, step) -> list[str]:
    """The Python attributes of `diagram`'s LeafSystems that `step()` changes: state kept
    outside the Context (a memo keyed on time, a lazily built spline, a log-once set)."""
    systems = list(_leaf_systems(diagram))
    before = _attributes(systems)
    step()
    after = _attributes(systems)
    return sorted(k for k in before.keys() | after.keys() if before.get(k) != after.get(k))


def test_the_attribute_check_finds_state_outside_the_context():
    class Counter(LeafSystem):
        def __init__(self):
            super().__init__()
            self.set_name("counter")
            self.ticks, self.fixed = 0, np.zeros(3)
            self.DeclarePeriodicPublishEvent(0.01, 0.0, self._tick)

        def _tick(self, context):
            self.ticks += 1

    builder = DiagramBuilder()
    builder.AddSystem(Counter())
    diagram = builder.Build()
    sim = Simulator(diagram)
    assert mutated_attributes(diagram, lambda: sim.AdvanceTo(0.05)) == ["counter.ticks"]


@pytest.mark.parametrize("name", ["trot", "door", "payload_human", "reach_torso_adaptation"])
def test_no_leaf_system_attribute_changes_while_simulating(name):
    """What the interleaved test above can miss (state that two Contexts happen to share the
    same value of, e.g. a spline built from a hold both Contexts capture alike): no attribute
    of any LeafSystem changes while the diagram simulates."""
    scenario = load_scenario(name)
    built = build(scenario)
    sim = _simulator(scenario, built)
    assert mutated_attributes(built.diagram, lambda: sim.AdvanceTo(0.2)) == []
