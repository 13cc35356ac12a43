"""Measurement noise and actuation latency of the simulated robot (alma/station/sensing.py)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.common.eigen_geometry import Quaternion
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

from alma.station.sensing import Sensing, StateNoise, VectorNoise, add_sensing, apply_state_noise, state_noise_sample

NQ, NV = 25, 24


def _state(rng):
    q = np.zeros(NQ)
    quat = rng.normal(size=4)
    q[:4] = quat / np.linalg.norm(quat)
    q[4:] = rng.normal(size=NQ - 4)
    return np.concatenate([q, rng.normal(size=NV)])


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.0, 0.2))
def test_state_noise_keeps_a_unit_quaternion_and_rotates_by_the_sample(seed, sigma):
    rng = np.random.default_rng(seed)
    x = _state(rng)
    s = Sensing(base_angle_noise=sigma, base_position_noise=0.01, joint_position_noise=0.02, velocity_noise=0.1)
    noise = state_noise_sample(rng, NQ, NV, s)
    y = apply_state_noise(x, noise, NQ)
    assert np.linalg.norm(y[:4]) == pytest.approx(1.0, abs=1e-12)
    # the relative rotation is exactly Exp(δθ): its angle is |δθ|
    rel = Quaternion(y[:4]).multiply(Quaternion(x[:4]).inverse())
    angle = 2 * np.arctan2(np.linalg.norm(rel.xyz()), abs(rel.w()))
    assert angle == pytest.approx(np.linalg.norm(noise[:3]), abs=1e-9)
    assert np.allclose(y[4:7] - x[4:7], noise[3:6])
    assert np.allclose(y[7:NQ] - x[7:NQ], noise[6 : NQ - 1])
    assert np.allclose(y[NQ:] - x[NQ:], noise[NQ - 1 :])


def _run(system, u, t_end):
    b = DiagramBuilder()
    src = b.AddSystem(ConstantVectorSource(u))
    sys_ = b.AddSystem(system)
    b.Connect(src.get_output_port(), sys_.get_input_port())
    log = b.AddSystem(VectorLogSink(len(u), publish_period=1e-3))
    b.Connect(sys_.get_output_port(), log.get_input_port())
    sim = Simulator(b.Build())
    sim.AdvanceTo(t_end)
    return log.FindLog(sim.get_context()).data()


def test_noise_is_reproducible_and_has_the_stated_spread():
    u = np.zeros(18)
    a = _run(VectorNoise(18, 0.5, 1000.0, seed=4), u, 0.5)
    b = _run(VectorNoise(18, 0.5, 1000.0, seed=4), u, 0.5)
    c = _run(VectorNoise(18, 0.5, 1000.0, seed=5), u, 0.5)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert np.std(a[:, 10:]) == pytest.approx(0.5, rel=0.1)
    x = _state(np.random.default_rng(0))
    y = _run(StateNoise(NQ, NV, Sensing(velocity_noise=0.2, seed=1)), x, 0.2)
    assert np.allclose(y[:NQ, 5:], x[:NQ, None])  # only the velocities were asked to be noisy
    assert np.std(y[NQ:, 5:] - x[NQ:, None]) == pytest.approx(0.2, rel=0.15)


def test_defaults_add_nothing_and_latency_delays_the_actuation(robot):
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph

    b = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(b, 0.001)
    plant.Finalize()
    n_before = len(b.GetSystems())
    add_sensing(b, plant, plant.world_body().model_instance(), Sensing(), 400.0)
    assert len(b.GetSystems()) == n_before
    with pytest.raises(ValueError, match="sensing.torque_noise"):
        Sensing(torque_noise=-1.0).check()
    # a 2-tick DiscreteTimeDelay at 400 Hz: a step at t = 0 shows at the output after 5 ms
    from pydrake.systems.primitives import DiscreteTimeDelay

    y = _run(DiscreteTimeDelay(1 / 400, 2, 1), np.array([1.0]), 0.02)
    times = np.arange(y.shape[1]) * 1e-3
    assert y[0, times < 0.0049].max() == 0.0 and y[0, times > 0.0051].min() == 1.0
