"""The state estimator in the loop (issue 15): `estimation: !Filter` in a scenario, the sim
station's raw sensors, the `StateEstimator` system between them and the controllers, its metrics against
the true state; the system's pure tick on both backends."""

from __future__ import annotations

import numpy as np
import pytest

from alma.estimation.estimation_config import Filter, TrueState
from alma.estimation.estimator_layout import STATUS
from alma.scenario import ScenarioError, load_scenario, load_scenario_text

ESTIMATOR_KEYS = (
    "estimator_velocity_rms_error_mps",
    "estimator_attitude_rms_error_deg",
    "estimator_height_rms_error_m",
    "estimator_drift_per_m",
    "estimator_yaw_drift_deg",
)


def test_scenarios_choose_the_filter_or_the_true_state():
    assert load_scenario_text("").estimation == Filter()  # the filter is the default
    s = load_scenario_text(
        "estimation: !Filter {backend: python, seed: 3, ground_sink_rate: 0.004}\n"
    )
    assert s.estimation == Filter(backend="python", seed=3, ground_sink_rate=0.004)
    assert isinstance(load_scenario_text("estimation: !TrueState {}\n").estimation, TrueState)


@pytest.mark.parametrize(
    "text, where",
    [
        ("estimation: !Filter {backend: gpu}\n", "estimation.backend: must be native or python"),
        ("estimation: !Filter {bogus: 1}\n", "estimation.bogus: unknown field"),
        (
            "estimation: !Kalman {}\n",
            "estimation: unknown type !Kalman (known: !TrueState, !Filter)",
        ),
        (
            "estimation: !Filter {kinematic_velocity_sigma: [1, 2]}\n",
            "estimation.kinematic_velocity_sigma: needs 3",
        ),
        ("estimation: !Filter {imu_noise_scale: 0}\n", "estimation.imu_noise_scale: must be > 0"),
        (
            "estimation: !TrueState {}\nbackend: lcm\n",
            "estimation: !TrueState over LCM reads the robot's own base estimate: set "
            "lcm.robot_base_estimate: true",
        ),
    ],
)
def test_a_bad_estimation_is_one_line_naming_the_file_and_field(text, where):
    with pytest.raises(ScenarioError) as e:
        load_scenario_text(text, "x.yaml")
    msg = str(e.value)
    assert msg.startswith("x.yaml: ") and where in msg and "\n" not in msg


def _with_filter(name: str, duration: float, **filter_fields):
    s = load_scenario(name)
    s.estimation = Filter(**filter_fields)
    s.duration = duration
    return s


@pytest.fixture(scope="module")
def trot_closed_loop():
    from alma.run import RunOptions, run

    return run(_with_filter("trot", 2.5), RunOptions())


def test_a_trot_with_the_filter_in_the_loop(trot_closed_loop):
    """The controllers read the filter's estimate (not the plant's state); metrics judged on the
    truth, the estimator's figures against it within the issue's targets."""
    res = trot_closed_loop
    m = res.metrics
    print({k: round(m[k], 5) for k in ESTIMATOR_KEYS})
    assert not m["fell"] and m["metrics_state"] == "true"
    assert m["estimator_velocity_rms_error_mps"] <= 0.05
    assert m["estimator_attitude_rms_error_deg"] <= 0.5
    assert m["estimator_yaw_drift_deg"] <= 1.0
    assert m["estimator_diverged"] == 0 and m["estimator_imu_rejected"] == 0
    ctx = res.simulator.get_context()
    estimate = res.built.state_log.FindLog(ctx).data()
    truth = res.built.true_state_log.FindLog(ctx).data()
    assert not np.array_equal(estimate, truth)  # an estimate, not the plant's state
    status = res.built.estimator_logs["status"].FindLog(ctx).data()
    assert status.shape[0] == STATUS.size and status[STATUS.index("feet_in_stance"), -1] >= 2


def test_the_station_exports_the_raw_sensors_and_the_true_state(trot_closed_loop):
    from alma.station import ports

    station = trot_closed_loop.built.station.diagram
    for name in ports.SENSOR_OUTPUTS + (
        ports.SIM_TRUE_STATE,
        "estimator_status",
        "estimator_covariance_diagonal",
    ):
        assert station.HasOutputPort(name), name
    ports.check_station(station, ports.PortSizes(25, 24, 18), sensors=True)


def test_true_state_scenarios_have_no_sensors_and_no_estimator():
    from alma.diagram import build
    from alma.station import ports

    s = load_scenario("stand")
    s.estimation = TrueState()
    built = build(s)
    assert not built.station.diagram.HasOutputPort(ports.MEASURED_IMU)
    assert built.estimator_logs == {}


@pytest.fixture(scope="module")
def recording():
    from experiments.estimator_replay import record

    rec, _ = record("trot", duration=1.5, seed=2)
    return rec


def test_the_tick_agrees_on_both_backends(recording):
    """`EstimatorPipeline` (observer, kinematics, filter) native against python on a recording."""
    from alma.estimation.estimator_pipeline import EstimatorPipeline
    from alma.robot.model import load_robot_model

    model = load_robot_model()[2]
    rec = recording
    pipes = [EstimatorPipeline(model, backend=b) for b in ("native", "python")]
    mems = [p.initial_memory(rec.true_state[0, :25], rec.true_state[0, 25:]) for p in pipes]
    worst = 0.0
    for k in range(rec.t.size):
        outs = []
        for i, p in enumerate(pipes):
            mems[i], out, forces = p.step(
                mems[i], rec.t[k], rec.imu[k], rec.q_j[k], rec.qd_j[k], rec.tau[k], rec.schedule[k]
            )
            outs.append((out, forces))
        (a, fa), (b, fb) = outs
        np.testing.assert_allclose(
            fa, fb, rtol=1e-7, atol=1e-6
        )  # N (the dynamics terms to rounding)
        np.testing.assert_allclose(a.state, b.state, rtol=1e-9, atol=1e-9)
        worst = max(worst, float(np.abs(a.state - b.state).max()))
    print(f"native against python pipeline, {rec.t.size} ticks: worst state difference {worst:.3g}")
    assert a.status_value("feet_in_stance") >= 2


def test_the_system_holds_between_ticks_and_keeps_its_memory_in_the_context():
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from alma.estimation.estimator_system import StateEstimator
    from alma.robot.model import load_robot_model
    from alma.station.sim.station import initial_robot_configuration

    model = load_robot_model()[2]
    q0 = initial_robot_configuration(load_scenario("stand"))[0]
    b = DiagramBuilder()
    est = b.AddSystem(StateEstimator(model, q0))
    imu = np.array([0.0, 0.0, -9.81, 0.0, 0.0, 0.0])  # at rest, the IMU upside down
    for name, value in (
        ("measured_imu", imu),
        ("measured_joint_positions", q0[7:]),
        ("measured_joint_velocities", np.zeros(18)),
        ("measured_joint_torques", np.zeros(18)),
        ("contact_state", np.r_[np.ones(4), 0.0]),
    ):
        b.Connect(
            b.AddSystem(ConstantVectorSource(value)).get_output_port(), est.GetInputPort(name)
        )
    diagram = b.Build()
    sims = [Simulator(diagram) for _ in range(2)]
    for sim in sims:
        sim.Initialize()
    ctx = est.GetMyContextFromRoot(sims[0].get_context())
    np.testing.assert_allclose(est.GetOutputPort("estimated_state").Eval(ctx)[:25], q0, atol=1e-12)
    sims[0].AdvanceTo(0.0025 * 10 + 0.001)  # between ticks: the tick of t = 25 ms held
    status = est.GetOutputPort("estimator_status").Eval(ctx)
    assert status[STATUS.index("ticks")] == 11  # tick 0 is the initial estimate
    sims[1].AdvanceTo(0.0025 * 3)
    other = est.GetMyContextFromRoot(sims[1].get_context())
    assert (
        est.GetOutputPort("estimator_status").Eval(other)[STATUS.index("ticks")] == 4
    )  # its own memory
    assert est.GetOutputPort("estimator_status").Eval(ctx)[STATUS.index("ticks")] == 11


def test_the_closed_loop_estimate_replays_exactly_from_its_logged_inputs(trot_closed_loop):
    """The run's logged sensor inputs through a fresh pipeline give the estimate the controllers
    read in the loop, bit for bit (and the python backend within 1e-9)."""
    from alma.estimation.estimator_wiring import replay_closed_loop

    res = trot_closed_loop
    ctx = res.simulator.get_context()
    t, states, in_loop = replay_closed_loop(res.built, ctx)
    assert t.size >= 900 and np.allclose(np.diff(t), 1 / 400)
    assert np.array_equal(states, in_loop)
    _, python, _ = replay_closed_loop(res.built, ctx, backend="python")
    np.testing.assert_allclose(python[:400], states[:400], rtol=1e-9, atol=1e-9)


def test_a_diverging_filter_engages_the_controllers_fallback_with_its_reason():
    """Failure injection: 1 s into `wbc_stand` the filter's velocity is set 1 m/s off (its
    covariance, standing, trusts it). Every leg-velocity innovation is then beyond the χ² gate; after `divergence_ticks` in a row the filter says diverged, and the WBC engages
    its fallback (posture hold) naming the reason; the robot, judged on the truth, stands."""
    from pydrake.systems.analysis import Simulator

    from alma.control.wbc_status import DIAGNOSTICS, FALLBACK_ESTIMATOR, diagnostics_metrics
    from alma.diagram import build
    from alma.estimation.estimator_layout import DIVERGED_INNOVATION, MEMORY, NOMINAL
    from alma.estimation.estimator_wiring import _estimator_of

    built = build(_with_filter("wbc_stand", 2.0))
    sim = Simulator(built.diagram)
    sim.Initialize()
    sim.AdvanceTo(1.0)
    est = _estimator_of(built)
    ctx = est.GetMyMutableContextFromRoot(sim.get_mutable_context())
    stored = ctx.get_mutable_discrete_state(est._stored).get_mutable_value()
    x = est.tick.slice("memory")
    memory = stored[x]
    memory[MEMORY.slice("x")][NOMINAL.slice("v")] += [1.0, 0.0, 0.0]
    stored[x] = memory
    sim.AdvanceTo(2.0)
    wbc = built.controller
    wctx = wbc.GetMyContextFromRoot(sim.get_context())
    d = wbc.GetOutputPort("diagnostics").Eval(wctx)
    status = built.station.diagram.GetOutputPort("estimator_status").Eval(
        built.station.diagram.GetMyContextFromRoot(sim.get_context())
    )
    assert status[STATUS.index("diverged")] == DIVERGED_INNOVATION
    assert (
        d[DIAGNOSTICS["in_fallback"]] == 1 and d[DIAGNOSTICS["last_reason"]] == FALLBACK_ESTIMATOR
    )
    m = diagnostics_metrics(d)
    assert m["fallback_first_reason"] == (
        "state estimator diverged: innovations beyond the chi-square gate"
    )
    assert 1.0 < m["fallback_first_s"] < 1.5
    truth = built.true_state_log.FindLog(sim.get_context()).data()
    assert truth[6].min() > 0.8 * truth[6, 0]  # the posture hold keeps it up
