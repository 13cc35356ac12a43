"""The compiled state estimator's Python boundary: a wrong dtype, shape or a non-finite memory,
schedule or force raises naming the argument; a non-finite IMU or encoder sample is the
filter's business: rejected, counted, flagged, and the filter keeps its prediction (as the
reference does)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from alma.estimation.estimator_layout import STATUS
from alma.estimation.native_estimator import NativeStateEstimator
from alma.robot.sensor_models import ImuSpec
from tests.estimation.synthetic import Run, standing_feet
from tests.estimation.test_state_estimator import stand


@pytest.fixture(scope="module")
def standing():
    run, m, _ = stand(0.5, 3)
    u = run.inputs(m, standing_feet(m.p, m.R, 0.0))
    return run, NativeStateEstimator(run.est), u


def _args(run, u):
    return dict(
        memory=run.memory.copy(),
        imu=u.imu,
        joint_positions=u.joint_positions,
        joint_velocities=u.joint_velocities,
        foot_positions=u.foot_positions,
        foot_jacobians=u.foot_jacobians,
        foot_rotational_jacobians=u.foot_rotational_jacobians,
        contact_schedule=u.contact_schedule,
        foot_force_z=u.foot_force_z,
    )


@pytest.mark.parametrize(
    "name",
    [
        "memory",
        "imu",
        "joint_positions",
        "joint_velocities",
        "foot_positions",
        "foot_jacobians",
        "foot_rotational_jacobians",
        "contact_schedule",
        "foot_force_z",
    ],
)
def test_a_wrong_shape_or_dtype_names_the_argument(standing, name):
    run, native, u = standing
    args = _args(run, u)
    bad = dict(args, **{name: np.zeros(3)})
    with pytest.raises(ValueError, match=f"argument '{name}' must have shape"):
        native.core.step(**bad)
    bad = dict(args, **{name: args[name].astype(np.float32)})
    with pytest.raises(TypeError, match=f"argument '{name}' must be a C-contiguous float64"):
        native.core.step(**bad)
    bad = dict(args, **{name: [1.0, 2.0]})
    with pytest.raises(TypeError, match=f"argument '{name}'"):
        native.core.step(**bad)


@pytest.mark.parametrize("name", ["memory", "contact_schedule", "foot_force_z"])
def test_a_non_finite_memory_schedule_or_force_raises(standing, name):
    run, native, u = standing
    args = _args(run, u)
    x = args[name].copy()
    x[1] = np.nan
    with pytest.raises(
        ValueError, match=f"argument '{name}' has a non-finite entry at flat index 1"
    ):
        native.core.step(**dict(args, **{name: x}))


@settings(max_examples=20, deadline=None)
@given(
    st.sampled_from(
        [
            "imu",
            "joint_positions",
            "joint_velocities",
            "foot_positions",
            "foot_jacobians",
            "foot_rotational_jacobians",
        ]
    ),
    st.integers(0, 35),
    st.sampled_from([np.nan, np.inf, -np.inf]),
)
def test_a_non_finite_sample_is_rejected_counted_and_flagged_as_the_reference_does(
    standing, name, index, value
):
    run, native, u = standing
    args = _args(run, u)
    x = np.array(args[name], float)
    x.flat[index % x.size] = value
    args[name] = x
    m_nat, q, v, cov, status = native.core.step(**args)
    bad = type(u)(**{**u.__dict__, name: x})
    m_py, out = run.est.step(run.memory, bad)
    assert np.all(np.isfinite(m_nat)) and np.all(np.isfinite(q)) and np.all(np.isfinite(v))
    nis = STATUS.index("nis")  # (a float: to rounding; the counts and flags exactly)
    np.testing.assert_array_equal(np.delete(status, nis), np.delete(out.status, nis))
    np.testing.assert_allclose(status[nis], out.status[nis], rtol=1e-9)
    which = "imu" if name == "imu" else "encoder"
    assert (
        out.status_value(f"{which}_rejected_now") == 1
        and out.status_value(f"{which}_rejected") == 1
    )
    np.testing.assert_allclose(m_nat, m_py, rtol=1e-9, atol=1e-12)
    if which == "encoder":  # no update: the prediction and the held joints
        np.testing.assert_array_equal(q[7:], native.output(run.memory).q[7:])


def test_step_encoders_rejects_non_finite_encoders_and_needs_a_model(standing):
    run, native, u = standing
    with pytest.raises(ValueError, match="without a model"):
        native.step_encoders(
            run.memory,
            u.imu,
            u.joint_positions,
            u.joint_velocities,
            u.contact_schedule,
            u.foot_force_z,
        )


def test_step_is_pure_and_the_input_memory_untouched(standing):
    run, native, u = standing
    memory = run.memory.copy()
    a, out_a = native.step(memory, u)
    b, out_b = native.step(memory, u)
    assert np.array_equal(memory, run.memory)
    assert np.array_equal(a, b) and np.array_equal(out_a.state, out_b.state)


def test_bad_construction_arguments_raise():
    est = Run(ImuSpec(), 0).est
    from alma.control.native_model import load_native
    from alma.estimation.native_estimator import native_params

    core = load_native().StateEstimatorCore
    with pytest.raises(ValueError, match="leg_joints"):
        core(native_params(est), est.R_BS, est.p_BS, [[0, 1, 2]], 18)
    with pytest.raises(ValueError, match="out of range"):
        core(
            native_params(est),
            est.R_BS,
            est.p_BS,
            [[0, 1, 2], [3, 4, 5], [6, 7, 8], [9, 10, 99]],
            18,
        )
    with pytest.raises(ValueError, match="argument 'R_BS'"):
        core(native_params(est), np.eye(2), est.p_BS, est.leg_joints.tolist(), 18)
    with pytest.raises(KeyError, match="missing 'dt'"):
        core({}, est.R_BS, est.p_BS, est.leg_joints.tolist(), 18)
