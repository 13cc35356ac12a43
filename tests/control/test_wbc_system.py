"""The WholeBodyController LeafSystem: ports, its 400 Hz update, and its safe output."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from alma.control.references import PORT_SIZES
from alma.control.wbc import STATUS_FALLBACK, STATUS_OK
from alma.control.wbc_config import TASK_NAMES, Wbc
from alma.control.wbc_system import WholeBodyController


def make(x):
    controller = WholeBodyController(Wbc())
    context = controller.CreateDefaultContext()
    controller.GetInputPort("estimated_state").FixValue(context, x)
    return controller, context


def test_ports_and_sizes(robot):
    _, _, model = robot
    controller, _ = make(np.concatenate([model.q_nominal, np.zeros(24)]))
    assert controller.GetInputPort("estimated_state").size() == 49
    for name, size in PORT_SIZES.items():
        assert controller.GetInputPort(name).size() == size
    assert controller.GetOutputPort("actuation").size() == 18
    assert controller.GetOutputPort("contact_wrenches").size() == 18
    assert controller.GetOutputPort("task_errors").size() == len(TASK_NAMES)
    assert controller.GetOutputPort("status").size() == 5


def test_updates_at_400_hz_and_holds_torques(robot):
    _, _, model = robot
    controller, context = make(np.concatenate([model.q_nominal, np.zeros(24)]))
    sim = Simulator(controller, context)
    sim.Initialize()
    tau0 = controller.GetOutputPort("actuation").Eval(context).copy()
    assert np.abs(tau0).max() > 1.0  # the robot's weight through the legs
    status = controller.GetOutputPort("status").Eval(context)
    assert status[0] == STATUS_OK and status[1] > 0
    sim.AdvanceTo(0.0024)  # before the second tick: held
    assert np.array_equal(controller.GetOutputPort("actuation").Eval(context), tau0)
    lam = controller.GetOutputPort("contact_wrenches").Eval(context)
    assert lam[2:12:3].sum() > 300  # ~35.7 kg · g on the feet


def test_nan_state_gives_a_finite_safe_output_and_says_so(robot):
    _, _, model = robot
    x = np.concatenate([model.q_nominal, np.zeros(24)])
    x[30] = np.nan
    controller, context = make(x)
    sim = Simulator(controller, context)
    sim.Initialize()
    sim.AdvanceTo(0.01)
    tau = controller.GetOutputPort("actuation").Eval(context)
    status = controller.GetOutputPort("status").Eval(context)
    assert np.all(np.isfinite(tau))
    assert status[0] == STATUS_FALLBACK and status[3] >= 4


def test_diagnostics_port_tells_when_and_why_the_fallback_engaged(robot):
    """The fallback's bookkeeping is state: one engagement (however long it lasts), its first
    time and reason on the `diagnostics` port, as the metrics read them; and it heals."""
    from alma.control.wbc_status import DIAGNOSTICS, DIAGNOSTICS_SIZE, diagnostics_metrics

    _, _, model = robot
    good = np.concatenate([model.q_nominal, np.zeros(24)])
    controller, context = make(good)
    assert controller.GetOutputPort("diagnostics").size() == DIAGNOSTICS_SIZE
    sim = Simulator(controller, context)
    sim.Initialize()
    sim.AdvanceTo(0.01)
    d = controller.GetOutputPort("diagnostics").Eval(context)
    assert d[DIAGNOSTICS["fallback_engagements"]] == 0 and d[DIAGNOSTICS["tick_s"]] > 0
    assert diagnostics_metrics(d) == {
        "abort_speed_spikes": 0,
        "priority1_relaxed_ticks": 0,
        "solver_hold_ticks": 0,
        "arm_yield_ticks": 0,
    }
    bad = good.copy()
    bad[30] = np.nan
    controller.GetInputPort("estimated_state").FixValue(context, bad)
    sim.AdvanceTo(0.02)  # four ticks in the fallback: one engagement
    controller.GetInputPort("estimated_state").FixValue(context, good)
    sim.AdvanceTo(0.03)
    d = controller.GetOutputPort("diagnostics").Eval(context)
    assert d[DIAGNOSTICS["in_fallback"]] == 0 and d[DIAGNOSTICS["last_reason"]] == 0
    m = diagnostics_metrics(d)
    assert m["fallback_engagements"] == 1
    assert m["fallback_first_reason"] == "non-finite estimated state"
    assert 0.01 <= m["fallback_first_s"] <= 0.0125
    assert controller.GetOutputPort("status").Eval(context)[3] == 4


@pytest.mark.parametrize("backend", ["native", "python"])
def test_a_diverged_estimator_engages_the_fallback_with_its_reason(robot, backend):
    """The estimator's `estimator_status` says diverged: the fallback holds the posture, and
    both backends name the reason the same way (the estimator's reason as the detail)."""
    from alma.control.wbc_status import DIAGNOSTICS, FALLBACK_ESTIMATOR, diagnostics_metrics
    from alma.estimation.estimator_layout import DIVERGED_INNOVATION, STATUS

    _, _, model = robot
    controller = WholeBodyController(Wbc(backend=backend))
    context = controller.CreateDefaultContext()
    controller.GetInputPort("estimated_state").FixValue(
        context, np.concatenate([model.q_nominal, np.zeros(24)])
    )
    status = np.zeros(STATUS.size)
    port = controller.GetInputPort("estimator_status")
    port.FixValue(context, status)
    sim = Simulator(controller, context)
    sim.Initialize()
    sim.AdvanceTo(0.01)
    assert controller.GetOutputPort("status").Eval(context)[0] == STATUS_OK
    status[STATUS.index("diverged")] = DIVERGED_INNOVATION
    port.FixValue(context, status)
    sim.AdvanceTo(0.02)
    d = controller.GetOutputPort("diagnostics").Eval(context)
    assert controller.GetOutputPort("status").Eval(context)[0] == STATUS_FALLBACK
    assert d[DIAGNOSTICS["last_reason"]] == FALLBACK_ESTIMATOR
    assert d[DIAGNOSTICS["last_detail"]] == DIVERGED_INNOVATION
    m = diagnostics_metrics(d)
    assert m["fallback_first_reason"] == (
        "state estimator diverged: innovations beyond the chi-square gate"
    )
    assert 0.01 <= m["fallback_first_s"] <= 0.0125
    tau = controller.GetOutputPort("actuation").Eval(context)
    assert np.all(np.isfinite(tau)) and np.abs(tau).max() > 1.0  # the posture hold, not zero
