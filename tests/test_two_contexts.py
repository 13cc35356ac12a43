"""Every LeafSystem keeps its mutable state in its Context (Drake's rule, `systems/framework/
state.h`): two Contexts of one diagram, stepped interleaved, each give exactly what one gives
alone. A system that kept a runtime in a Python attribute (a planner's schedule, a cache keyed
on time, an observer's memory) would mix the two runs and fail this.

The WBC LeafSystem and the momentum observers move their state into the Context on branch
native2: until then the plain test is an expected failure, and `test_..._with_the_wbc_held_per_
context` holds those objects per Context (a test-only shim), which checks every other system.
"""

from __future__ import annotations

import collections
import copy
import functools
import types
import weakref

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from alma.control.wbc_system import WholeBodyController
from alma.diagram import build
from alma.planning.system import LocomotionPlanner
from alma.robot.model import load_robot_model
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
# row 1, its solve time (`wbc_system.py`).
TIMINGS = {"status": 1}


def _logs(built, sim) -> dict[str, np.ndarray]:
    ctx = sim.get_context()
    sinks = {"state": built.state_log, "torque": built.torque_log, **built.logs}
    out = {name: sink.FindLog(ctx).data().copy() for name, sink in sinks.items()}
    for name, row in TIMINGS.items():
        if name in out:
            out[name][row] = 0.0
    return out


NATIVE2 = pytest.mark.xfail(
    strict=True, reason="WBC/observer state moves into the Context on branch native2"
)

# The Python attributes that still hold state (branch native2 moves them into the Context), by
# class, with the event handlers that use them.
HELD = {
    WholeBodyController: (
        ("core", "_in_fallback", "_hold_cache", "last_output", "last_update_s", "fallback_events"),
        ("_capture", "_update"),
    ),
    LocomotionPlanner: (("_observer",), ("_initialize", "_update")),
}


def _held_per_context(monkeypatch):
    """Patches the HELD handlers to swap the HELD attributes in and out per Context: as if they
    lived in it. The robot's plant and model are shared (immutable)."""
    plant, _, model = load_robot_model()
    shared = {id(plant): plant, id(model): model}
    for cls, (attrs, handlers) in HELD.items():
        for handler in handlers:
            monkeypatch.setattr(cls, handler, _swapping(getattr(cls, handler), attrs, shared))


def _copy(x, memo: dict):
    """A deep copy that shares what cannot be copied (Drake's plant, frames: immutable here)."""
    if id(x) in memo:
        return memo[id(x)]
    if isinstance(x, (types.FunctionType, types.BuiltinFunctionType, type, weakref.ref)):
        return x
    if isinstance(x, types.MethodType):  # bound to the copy of its object
        return types.MethodType(x.__func__, _copy(x.__self__, memo))
    if type(x).__module__.startswith("pydrake"):
        try:
            y = copy.deepcopy(x)
        except TypeError:  # a plant, a frame: shared
            y = x
    elif isinstance(x, np.ndarray):  # views stay views (of the copied base): buffers are shared
        base = x
        while isinstance(base.base, np.ndarray):
            base = base.base
        if base is x or not base.flags.c_contiguous:
            y = x.copy()
        else:
            offset = x.__array_interface__["data"][0] - base.__array_interface__["data"][0]
            y = np.ndarray(
                x.shape, x.dtype, buffer=_copy(base, memo), offset=offset, strides=x.strides
            )
    elif isinstance(x, dict):
        y = memo[id(x)] = type(x)()
        y.update((k, _copy(v, memo)) for k, v in x.items())
    elif isinstance(x, (list, collections.deque)):
        y = memo[id(x)] = type(x)()
        y.extend(_copy(v, memo) for v in x)
    elif isinstance(x, tuple):
        y = tuple(_copy(v, memo) for v in x)
        y = type(x)(*y) if hasattr(x, "_fields") else y
    elif hasattr(x, "__dict__"):
        y = memo[id(x)] = copy.copy(x)
        y.__dict__.update({k: _copy(v, memo) for k, v in x.__dict__.items()})
    else:
        y = copy.deepcopy(x, memo)
    memo[id(x)] = y
    return y


def _swapping(handler, attrs, shared):
    # id(context) -> (context, attributes): holding the Context's Python object keeps its id (a
    # wrapper that is let go is made anew, under another id, at the next call).
    per_context: dict[int, tuple] = {}
    pristine: dict[int, dict] = {}  # id(system) -> its attributes before any run

    @functools.wraps(handler)
    def wrapped(self, context, state):
        if id(self) not in pristine:
            pristine[id(self)] = {a: getattr(self, a) for a in attrs}
        if id(context) not in per_context:
            per_context[id(context)] = (context, _copy(pristine[id(self)], dict(shared)))
        mine = per_context[id(context)][1]
        for a in attrs:
            setattr(self, a, mine[a])
        try:
            return handler(self, context, state)
        finally:
            per_context[id(context)] = (context, {a: getattr(self, a) for a in attrs})

    return wrapped


_ALONE: dict[str, dict] = {}


def _check(name):
    scenario = load_scenario(name)
    built = build(scenario)
    duration = DURATION[name]
    if name not in _ALONE:  # one Context alone (the same with or without the shim)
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


@NATIVE2
@pytest.mark.parametrize("name", sorted(DURATION))
def test_two_contexts_stepped_interleaved_each_give_what_one_gives_alone(name):
    _check(name)


@pytest.mark.parametrize("name", sorted(DURATION))
def test_two_contexts_with_the_wbc_held_per_context(name, monkeypatch):
    _held_per_context(monkeypatch)
    _check(name)
