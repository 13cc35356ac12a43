"""The compiled state estimator against the numpy reference (issue 15): thousands of ticks of a
synthetic walk with stance switches, slips and rejected IMU and encoder samples, and a recorded
closed-loop trot, stepped through both filters each on its own memory: every tick's state,
covariance diagonal, status and memory agree within 1e-9. The core's leg kinematics (Pinocchio)
agree with the replay's (Drake) on the recording."""

from __future__ import annotations

import numpy as np
import pytest

from alma.estimation.estimator_layout import BOOK, MEMORY, STATUS, EstimatorConfig, EstimatorInputs
from alma.estimation.native_estimator import NativeStateEstimator
from alma.robot.sensor_models import ImuSpec
from tests.estimation.synthetic import DT, FEET_B, Motion, Run, tilted

TOL = 1e-9
NIS = STATUS.index("nis")


def _close(a, b, what, k):
    a, b = np.asarray(a), np.asarray(b)
    err = np.abs(a - b).max() if a.size else 0.0
    assert err <= TOL * (1.0 + np.abs(b).max()), f"tick {k}: {what} differs by {err:.3g}"


def compare(est, native, memory0, inputs) -> dict:
    """Both filters over `inputs` from `memory0`; asserts every tick; returns the last status."""
    m_py = m_nat = memory0
    worst = 0.0
    for k, u in enumerate(inputs):
        m_py, o_py = est.step(m_py, u)
        m_nat, o_nat = native.step(m_nat, u)
        np.testing.assert_array_equal(
            np.delete(o_nat.status, NIS), np.delete(o_py.status, NIS), err_msg=f"tick {k}: status"
        )  # (counts and flags exactly)
        _close(o_nat.status[NIS], o_py.status[NIS], "nis", k)
        _close(o_nat.state, o_py.state, "state", k)
        _close(o_nat.covariance_diagonal, o_py.covariance_diagonal, "covariance", k)
        _close(m_nat, m_py, "memory", k)
        worst = max(worst, float(np.abs(o_nat.state - o_py.state).max()))
    print(f"{len(inputs)} ticks: worst state difference {worst:.3g}")
    return dict(zip(STATUS.names, o_py.status))


def _replace(u: EstimatorInputs, **changes) -> EstimatorInputs:
    return EstimatorInputs(**{**u.__dict__, **changes})


def synthetic_walk(seconds: float, seed: int, config=None):
    """A base walking at 0.4 m/s on diagonal pairs (0.3 s stance, 0.05 s all four down), a foot
    sliding now and then, NaN IMU and encoder samples: (run, initial memory, inputs)."""
    R = tilted(1.0, -2.0, 30.0)
    v = R @ np.array([0.4, 0.05, 0.0])
    p = np.array([0.0, 0.0, 0.55])
    run = Run(ImuSpec(), seed, config)
    rng = np.random.default_rng(seed)
    pairs = ((0, 3), (1, 2))
    contacts = p + FEET_B @ R.T
    contacts[:, 2] = 0.0
    inputs, memory0 = [], None
    slide_foot, slide_until = 0, -1
    n = int(round(seconds / DT))
    for k in range(n):
        phase = (k * DT) % 0.7
        down = np.ones(4, bool) if phase < 0.05 or 0.35 <= phase < 0.4 else np.zeros(4, bool)
        if not down.all():
            down[list(pairs[0] if phase < 0.35 else pairs[1])] = True
        m = Motion(R, p.copy(), v.copy())
        for i in range(4):
            if not down[i]:  # swing: the next foothold under the nominal foot ahead
                c = p + v * 0.2 + R @ FEET_B[i]
                contacts[i] = [c[0], c[1], 0.0]
        shown = np.where(down[:, None], contacts, np.nan)
        u = run.inputs(m, shown)
        run.k += 1  # the IMU's sample index
        if memory0 is None:
            memory0 = run.est.initial_memory(_q(m), np.r_[np.zeros(3), v, np.zeros(18)])
        if k % 700 == 350:  # a foot slides for 0.1 s at 0.5 m/s
            slide_foot, slide_until = int(rng.integers(4)), k + 40
        if k < slide_until and down[slide_foot]:
            qd = u.joint_velocities.copy()
            qd[3 * slide_foot : 3 * slide_foot + 3] += np.array([0.5, 0, 0]) @ R
            u = _replace(u, joint_velocities=qd)
        if k % 457 == 200:
            u = _replace(u, imu=np.array([np.nan, 0, 0, 0, np.inf, 0]))
        if k % 613 == 300:
            u = _replace(
                u, joint_positions=np.full(18, np.nan), foot_positions=np.full((4, 3), np.nan)
            )
        inputs.append(u)
        p = p + v * DT
    return run, memory0, inputs


def _q(m: Motion) -> np.ndarray:
    from alma.common.so3 import wxyz_from_matrix  # (the test helper only)

    return np.r_[wxyz_from_matrix(m.R), m.p, np.zeros(18)]


@pytest.fixture(scope="module")
def walk():
    return synthetic_walk(10.0, 5)


def test_layouts_agree():
    run = Run(ImuSpec(), 0)
    core = NativeStateEstimator(run.est).core
    assert core.memory_size == MEMORY.size
    assert [(n, o, s) for n, (o, s) in core.memory_layout] == [
        (n, MEMORY.slice(n).start, MEMORY.slice(n).stop - MEMORY.slice(n).start)
        for n in MEMORY.names
    ]
    assert [(n, o, s) for n, (o, s) in core.book_layout] == [
        (n, BOOK.slice(n).start, BOOK.slice(n).stop - BOOK.slice(n).start) for n in BOOK.names
    ]
    assert list(core.status_names) == list(STATUS.names)


def test_initial_memory_and_output_agree(walk):
    run, memory0, _ = walk
    native = NativeStateEstimator(run.est)
    q0 = _q(Motion(tilted(), np.array([0.1, 0.2, 0.5]), np.zeros(3)))
    v0 = np.r_[0.1, -0.2, 0.3, 0.4, 0.0, -0.1, np.linspace(-1, 1, 18)]
    _close(native.initial_memory(q0, v0), run.est.initial_memory(q0, v0), "initial memory", 0)
    a, b = native.output(memory0), run.est.output(memory0)
    _close(a.state, b.state, "state", 0)
    np.testing.assert_array_equal(a.status, b.status)


def test_a_synthetic_walk_with_slips_and_rejected_samples_agrees(walk):
    run, memory0, inputs = walk
    status = compare(run.est, NativeStateEstimator(run.est), memory0, inputs)
    assert len(inputs) >= 4000
    assert status["imu_rejected"] >= 8 and status["encoder_rejected"] >= 6
    assert status["slips"] >= 1  # the slip gate's branch ran
    assert status["diverged"] == 0


def test_ground_sink_and_no_compliance_agree():
    run, memory0, inputs = synthetic_walk(
        2.0,
        9,
        EstimatorConfig(
            ground_sink_rate=0.004, ground_compliance=2e-5, foot_stiffness=0.0, trust_ramp_s=0.0
        ),
    )
    compare(run.est, NativeStateEstimator(run.est), memory0, inputs)


def test_a_settling_ground_sink_agrees():
    run, memory0, inputs = synthetic_walk(
        2.0, 9, EstimatorConfig(ground_compliance=4e-5, ground_settling_time=0.25)
    )
    compare(run.est, NativeStateEstimator(run.est), memory0, inputs)


def test_every_stance_foot_gated_out_sets_the_innovation_flag_on_both(walk):
    """Every leg's first joint reads 1 rad/s too fast for 0.15 s: every stance foot's velocity
    disagrees with the prediction and is gated out as a slip, tick after tick; no leg agreeing
    counts as beyond the gate, and after `divergence_ticks` in a row the filter says diverged."""
    from alma.estimation.estimator_layout import DIVERGED_INNOVATION

    run, memory0, inputs = walk
    bad = list(inputs[:1060])
    for k in range(1000, 1060):
        legs = np.tile([1.0, 0.0, 0.0], 4)
        qd = bad[k].joint_velocities + np.r_[legs, np.zeros(6)]
        bad[k] = _replace(bad[k], joint_velocities=qd)
    status = compare(run.est, NativeStateEstimator(run.est), memory0, bad)
    assert status["diverged"] == DIVERGED_INNOVATION


def test_divergence_flags_agree():
    config = EstimatorConfig(
        kinematic_velocity_sigma=(1e-4, 1e-4, 1e-4),
        kinematic_position_sigma=1e-5,
        slip_gate=1e12,
        divergence_ticks=5,
        max_xy_sigma=0.01,
    )
    run, memory0, inputs = synthetic_walk(1.0, 2, config)
    status = compare(run.est, NativeStateEstimator(run.est), memory0, inputs)
    assert status["diverged"] != 0


@pytest.fixture(scope="module")
def trot():
    from experiments.estimator_replay import record, replay

    rec, _ = record("trot", duration=2.5, seed=4)
    return rec, replay(rec, keep_inputs=True)


def test_a_recorded_trot_agrees(trot):
    from experiments.estimator_replay import make_estimator

    rec, res = trot
    est, _ = make_estimator()
    status = compare(est, NativeStateEstimator(est), res["initial_memory"], res["inputs"])
    assert status["ticks"] == rec.t.size >= 1000


def test_the_core_leg_kinematics_agree_with_drake(trot):
    from experiments.estimator_replay import make_estimator

    rec, res = trot
    est, kin = make_estimator()
    native = NativeStateEstimator(est, kin.model)
    worst = 0.0
    for k in range(0, rec.t.size, 7):
        p, J, Jw = native.leg_kinematics(rec.q_j[k])
        u = res["inputs"][k]
        for a, b in (
            (p, u.foot_positions),
            (J, u.foot_jacobians),
            (Jw, u.foot_rotational_jacobians),
        ):
            worst = max(worst, float(np.abs(a - b).max()))
    print(f"leg kinematics: Pinocchio against Drake, worst {worst:.3g}")
    assert worst <= 1e-12
    # a whole tick from the raw sensors equals the tick on the replay's kinematics
    m_a = m_b = res["initial_memory"]
    for u in res["inputs"][:400]:
        m_a, o_a = native.step_encoders(
            m_a, u.imu, u.joint_positions, u.joint_velocities, u.contact_schedule, u.foot_force_z
        )
        m_b, o_b = native.step(m_b, u)
        _close(o_a.state, o_b.state, "state", 0)


@pytest.fixture
def native_synthetic(monkeypatch):
    """tests/estimation/synthetic.py's runs on the compiled filter."""
    import tests.estimation.synthetic as syn

    reference = syn.estimator
    monkeypatch.setattr(
        syn, "estimator", lambda config=None: NativeStateEstimator(reference(config))
    )


def test_the_compiled_filter_passes_the_filter_alone_acceptance(native_synthetic):
    """Issue 15's filter-alone acceptance on the compiled core: standing with a noisy, biased IMU
    (10 s here; 60 s below with --run-slow): drift <= 1 cm, roll/pitch <= 0.2°; Pronto's 2 s drop:
    landing height within 2 cm."""
    from tests.estimation.test_state_estimator import _check_standing, drop_and_land

    _check_standing(10.0, 7)
    err, out = drop_and_land(3)
    assert all(abs(e[2]) <= 0.02 for e in err.values()) and out.status_value("diverged") == 0


@pytest.mark.slow
def test_the_compiled_filter_standing_60_s(native_synthetic):
    from tests.estimation.test_state_estimator import _check_standing

    for seed in (0, 1, 2):
        _check_standing(60.0, seed)
