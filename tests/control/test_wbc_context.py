"""The whole-body controller keeps all its state in the Context, for both backends: one memory
layout for the Python reference and the compiled core, and two contexts of one diagram,
simulated interleaved, give bit for bit what each gives alone."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from alma.control.wbc_status import DIAGNOSTICS_TIMINGS, STATUS


def test_both_backends_share_one_memory_layout(robot):
    from alma.control.native import NativeWholeBodyControl
    from alma.control.wbc import WholeBodyControl
    from alma.control.wbc_config import Wbc

    plant, _, model = robot
    py, nat = WholeBodyControl(plant, model, Wbc()), NativeWholeBodyControl(plant, model, Wbc())
    assert list(py.memory_layout.items()) == list(nat.memory_layout.items())
    assert py.memory_size == nat.memory_size
    np.testing.assert_array_equal(py.initial_memory(), nat.initial_memory())


def test_backend_is_native_by_default_and_validated(tmp_path):
    from alma.control.wbc_config import Wbc
    from alma.scenario import ScenarioError, load_scenario

    assert Wbc().backend == "native"
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nduration: 1.0\ncontroller: !Wbc {backend: fortran}\n")
    with pytest.raises(ScenarioError, match="controller.backend"):
        load_scenario(str(bad))


def _simulate(built, scenario, contexts, t_end: float, chunk: float = 0.0125):
    """Simulators on the contexts, advanced in turns of `chunk` seconds up to `t_end`."""
    sims = []
    for ctx in contexts:
        sim = Simulator(built.diagram, ctx)
        ApplySimulatorConfig(scenario.simulator, sim)
        sim.Initialize()
        sims.append(sim)
    t = 0.0
    while t < t_end - 1e-12:
        t = min(t + chunk, t_end)
        for sim in sims:
            sim.AdvanceTo(t)


def _outcome(built, ctx) -> dict:
    """Everything a run leaves that must not depend on another context (timings excepted)."""
    c = built.controller
    cc = c.GetMyContextFromRoot(ctx)
    diag = c.GetOutputPort("diagnostics").Eval(cc).copy()
    diag[list(DIAGNOSTICS_TIMINGS)] = 0.0
    status = c.GetOutputPort("status").Eval(cc).copy()
    status[STATUS["solve_time_s"]] = 0.0
    out = {
        "state_log": built.state_log.FindLog(ctx).data().copy(),
        "torque_log": built.torque_log.FindLog(ctx).data().copy(),
        "memory": c.memory(cc).copy(),
        "diagnostics": diag,
        "status": status,
    }
    ports = ("actuation", "torque_demand", "contact_wrenches", "task_errors", "payload_estimate")
    for name in ports:
        out[name] = c.GetOutputPort(name).Eval(cc).copy()
    return out


def _perturbed_context(built):
    """A context whose robot starts elsewhere: the arm's first joints and the base moved."""
    ctx = built.diagram.CreateDefaultContext()
    plant = built.station.plant
    pc = plant.GetMyMutableContextFromRoot(ctx)
    q = plant.GetPositions(pc).copy()
    q[4] += 0.03
    q[-6] += 0.2
    q[-5] += 0.1
    plant.SetPositions(pc, q)
    return ctx


@pytest.mark.parametrize("backend", ["native", "python"])
@pytest.mark.parametrize("name", ["gripper_circle", "payload_stand"])
def test_two_contexts_interleaved_equal_each_alone(name, backend):
    from alma.diagram import build
    from alma.scenario import load_scenario

    scenario = load_scenario(name)
    scenario.controller.backend = backend
    built = build(scenario)
    t_end = 0.25
    alone = []
    for make in (built.diagram.CreateDefaultContext, lambda: _perturbed_context(built)):
        ctx = make()
        _simulate(built, scenario, [ctx], t_end)
        alone.append(_outcome(built, ctx))
    pair = [built.diagram.CreateDefaultContext(), _perturbed_context(built)]
    _simulate(built, scenario, pair, t_end)
    for k, ctx in enumerate(pair):
        got = _outcome(built, ctx)
        for key, value in alone[k].items():
            np.testing.assert_array_equal(got[key], value, err_msg=f"context {k}: {key}")
    assert not np.array_equal(alone[0]["memory"], alone[1]["memory"])  # (the two runs differ)
    assert alone[0]["state_log"].shape[1] > 50
    if name == "payload_stand":  # the arm observer and the identification ran from the Context
        assert alone[0]["payload_estimate"][0] > 0.5
