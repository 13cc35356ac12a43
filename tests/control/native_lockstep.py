"""Lock-step runs for the agreement tests: a shipped scenario in closed loop with the Python
reference (`WholeBodyControl`, backend python) in control, and at every 400 Hz tick the compiled
core
(`NativeWholeBodyControlAdapter`) given the very same (q, u, references, measured torques, time).
Each tick's pair of outputs is recorded; the tests compare them."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from alma.control.native import NativeWholeBodyControlAdapter
from alma.control.wbc_stateful import StatefulWholeBodyControl
from alma.robot.model import load_robot_model


@dataclass
class Tick:
    q: np.ndarray
    u: np.ndarray
    refs: object
    tau_measured: np.ndarray | None
    now: float | None
    python: object  # WbcOutput
    native: object  # WbcOutput


@dataclass
class Lockstep:
    scenario: str
    ticks: list = field(default_factory=list)


def run_lockstep(name: str, n_ticks: int, edit=None, perturb=None) -> Lockstep:
    """`edit(scenario)`: change the scenario before the build; `perturb(k, q, u, refs)`: the
    inputs of tick k as both controllers see them (returns (q, u, refs))."""
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

    from alma.diagram import build
    from alma.scenario import load_scenario

    scenario = load_scenario(name)
    scenario.controller.backend = "python"
    if edit is not None:
        edit(scenario)
    built = build(scenario)
    core = built.controller.core
    plant, _, model = load_robot_model()
    native = NativeWholeBodyControlAdapter(plant, model, scenario.controller)
    python = StatefulWholeBodyControl(plant, model, scenario.controller)  # (its last memory)
    record = Lockstep(name)
    python_step = core.step

    def step(q, u, refs, tau_measured, now, memory):
        if perturb is not None:
            q, u, refs = perturb(len(record.ticks), q.copy(), u.copy(), refs)
        out, memory = python_step(q, u, refs, tau_measured, now, memory)
        python.memory = memory
        nat = native.step(q, u, refs, tau_measured, now)
        tm = None if tau_measured is None else np.array(tau_measured)
        record.ticks.append(Tick(np.array(q), np.array(u), refs, tm, now, out, nat))
        return out, memory

    core.step = step
    simulator = Simulator(built.diagram)
    ApplySimulatorConfig(scenario.simulator, simulator)
    simulator.Initialize()
    simulator.AdvanceTo((n_ticks - 1) / scenario.controller.rate_hz)
    record.native = native
    record.python = python
    return record


def disagreements(record: Lockstep, rtol: float = 1e-6) -> list[str]:
    """Ticks where τ differs beyond rtol (relative to max(1, |τ|)), or status or paths differ."""
    bad = []
    for k, t in enumerate(record.ticks):
        p, n = t.python, t.native
        scale = max(1.0, float(np.abs(p.tau).max()))
        err = float(np.abs(p.tau - n.tau).max()) / scale
        # τ_d before the clamp, and the clamp count (issue 18's torque checks read them)
        err_d = float(np.abs(p.tau_demand - n.tau_demand).max()) / max(
            1.0, float(np.abs(p.tau_demand).max())
        )
        pp, np_ = p.timing.get("paths"), n.timing.get("paths")
        if (
            err > rtol
            or err_d > rtol
            or p.clamped != n.clamped
            or p.status != n.status
            or pp != np_
        ):
            bad.append(
                f"tick {k} (t = {t.now}): |Δτ|/|τ| = {err:.2e}, |Δτ_d|/|τ_d| = {err_d:.2e}, "
                f"clamped {p.clamped}/{n.clamped}, status {p.status}/{n.status}, "
                f"paths {pp}/{np_}, messages {p.message!r}/{n.message!r}"
            )
    return bad
