"""The degradation ladder as a run sees it (`wbc_ladder`): each rung counted on the WBC's
`status` / `diagnostics` ports and in the run's metrics, both backends."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from alma.control.tasks import yield_fraction
from alma.control.wbc_config import Wbc
from alma.control.wbc_status import DIAGNOSTICS, STATUS_PRIORITY1_RELAXED
from alma.run import RunOptions, run
from alma.scenario import load_scenario


def _run(backend: str, duration: float = 0.05, **controller):
    s = load_scenario("wbc_stand")
    s.controller.backend = backend
    for k, v in controller.items():
        setattr(s.controller, k, v)
    result = run(s, RunOptions(duration=duration))
    ctx = result.simulator.get_context()
    logs = result.built.logs
    status = logs["status"].FindLog(ctx).data()
    diag = logs["diagnostics"].FindLog(ctx).data()
    return result.metrics, status, diag


@pytest.mark.parametrize("backend", ["native", "python"])
def test_rung_a_is_counted_and_reported(backend):
    """f_min beyond what the joints can hold: every tick relaxed, none falls back."""
    m, status, diag = _run(backend, min_normal_force=5000.0)
    ticks = status.shape[1] - 1  # (the first sample: the initialization's tick)
    assert (status[0, 1:] == STATUS_PRIORITY1_RELAXED).all()
    assert m["priority1_relaxed_ticks"] >= ticks and m["fallback_ticks"] == 0
    assert diag[DIAGNOSTICS["priority1_relaxed_ticks"], -1] == m["priority1_relaxed_ticks"]
    assert m["solver_hold_ticks"] == 0


@pytest.mark.parametrize("backend", ["native", "python"])
def test_nominal_runs_count_no_rung(backend):
    m, status, diag = _run(backend)
    assert (status[0] == 0).all()
    for key in ("priority1_relaxed_ticks", "solver_hold_ticks", "arm_yield_ticks"):
        assert m[key] == 0 and diag[DIAGNOSTICS[key], -1] == 0


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-3.0, 3.0), min_size=6, max_size=6))
def test_rung_b_bounds_the_gripper_error_it_acts_on(e):
    """The relaxed reference is within arm_yield_error_m / _rad of the gripper, and y is the
    least that does it (0 when the error is already within)."""
    cfg = Wbc()
    e = np.array(e)
    y = yield_fraction(e, cfg)
    assert 0.0 <= y < 1.0
    n_r, n_p = np.linalg.norm(e[:3]), np.linalg.norm(e[3:])
    assert (1 - y) * n_p <= cfg.arm_yield_error_m * (1 + 1e-12)
    assert (1 - y) * n_r <= cfg.arm_yield_error_rad * (1 + 1e-12)
    if y > 0:  # one of the two bounds is tight
        assert max(
            (1 - y) * n_p / cfg.arm_yield_error_m, (1 - y) * n_r / cfg.arm_yield_error_rad
        ) == (pytest.approx(1.0))
