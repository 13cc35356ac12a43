"""Per-run checks shared by the closed-loop locomotion tests (tests/test_locomotion.py,
tests/test_gaits.py).

`check_run` asserts, for one run of a locomotion scenario (planner + WBC on the simulated robot):
no fall (the base stays above 0.75 of its nominal height, roll and pitch below `max_tilt`, 0.1 rad
by default), no NaN, no clamping (the WBC's demanded torques within their limits, max |tau_d|/limit
<= 1 + 1e-6, the torque-limit task's tolerance: `clamp_ticks` 0),
no WBC fallback, no WBC QP failure, no joint-limit violation, every planned ZMP sample inside its
support polygon (after t_now, 1 mm tolerance, `LocomotionCore._check_zmp`), no failed or
infeasible COM plan, the achieved mean velocity of each command segment within `v_tol` of the
command and `velocity_rms_error` below `v_rms` (0.03 m/s; each test passes ~3× its measured
figure) over the segments, and -- on flat ground -- no early
touchdown (`early_touchdowns`: the detector must not fire spuriously), and the physical ZMP --
the centre of pressure of the simulated feet's contact forces -- never more than `cop_outside`
(1.2 cm; measured at most 4.8 mm, in `pace` and `gait_transitions`) outside the planned support
polygon while the loaded feet are the planned stance feet (`alma/metrics_cop.py`).
"""

from __future__ import annotations

import numpy as np


def run_scenario(name, duration=None, **changes):
    """Run shipped scenario `name` (optionally shortened); `changes` set scenario attributes."""
    from alma.run import RunOptions, run
    from alma.scenario import load_scenario

    scenario = load_scenario(name)
    for key, value in changes.items():
        setattr(scenario, key, value)
    return run(scenario, RunOptions(duration=duration))


def check_run(result, v_tol=0.05, max_tilt=0.1, early_touchdowns=0, cop_outside=0.012, v_rms=0.03):
    """The per-run checks (module docstring); returns the metrics. `early_touchdowns=None`
    skips the early touchdown count (a scenario with an obstacle), `cop_outside=None` the
    physical ZMP's."""
    m = result.metrics
    model = result.built.station.model
    X = result.built.judged_state_log.FindLog(result.simulator.get_context()).data()
    assert m["nan_count"] == 0 and m["fell"] is False
    assert X[6].min() > 0.75 * model.nominal_base_height
    assert m["max_roll_rad"] < max_tilt and m["max_pitch_rad"] < max_tilt
    assert m["clamp_ticks"] == 0 and m["max_torque_demand_ratio"] <= 1.0 + 1e-6
    assert m["fallback_ticks"] == 0 and m["qp_failures"] == 0 and m["joint_limit_violations"] == 0
    assert m["com_plan_failures"] == 0 and m["com_plan_infeasible"] == 0
    assert m["zmp_samples_checked"] > 1000 and m["zmp_violations"] == 0
    assert m["velocity_segments"], "no command segment long enough to measure"
    for seg in m["velocity_segments"]:
        assert np.allclose(seg["achieved"][:2], seg["commanded"][:2], atol=v_tol), seg
    assert m["velocity_rms_error"] < v_rms
    if early_touchdowns is not None:
        assert m["early_touchdowns"] == early_touchdowns, m["early_touchdown_events"]
    assert m["cop_samples"] > 500
    if cop_outside is not None:
        assert m["cop_support_max_violation_m"] < cop_outside
    return m


def contacts(result):
    """(4, T) planned stance flags LF, RF, LH, RH (the planner's `contact_state` log)."""
    return (
        result.built.logs["contact_state"].FindLog(result.simulator.get_context()).data()[:4] > 0.5
    )


def segment(m, t0):
    """Achieved (vx, vy, yaw rate) of the command segment measured from t0."""
    return next(s for s in m["velocity_segments"] if abs(s["t0"] - t0) < 1e-6)["achieved"]
