"""Measurement noise and actuation latency of the simulated robot (alma/station/sensing.py)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.common.eigen_geometry import Quaternion
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

from alma.station.sensing import (
    Sensing,
    StateNoise,
    VectorNoise,
    add_sensing,
    apply_state_noise,
    state_noise_sample,
)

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
    s = Sensing(
        base_angle_noise=sigma,
        base_position_noise=0.01,
        joint_position_noise=0.02,
        velocity_noise=0.1,
    )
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


PENDULUM = """<sdf version="1.7"><model name="pendulum">
  <link name="arm"><inertial><mass>1</mass><inertia><ixx>0.01</ixx><iyy>0.01</iyy><izz>0.01</izz>
    <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial></link>
  <joint name="hinge" type="revolute"><parent>world</parent><child>arm</child>
    <axis><xyz>0 1 0</xyz><limit><effort>10</effort></limit></axis></joint></model></sdf>"""


class TickCounter(LeafSystem):
    """A controller stand-in: at its k-th periodic update (0, 1, ...) it outputs k, held."""

    def __init__(self, rate_hz):
        super().__init__()
        self._k = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / rate_hz, 0.0, self._tick)
        self.DeclareStateOutputPort("y", self._k)

    def _tick(self, context, state):
        k = context.get_discrete_state(self._k).GetAtIndex(0)
        state.get_mutable_vector(self._k).SetAtIndex(0, k + 1 if context.get_time() > 0 else 0)


@pytest.mark.parametrize("latency, rate_hz", [(0, 400.0), (1, 400.0), (2, 400.0), (3, 200.0)])
def test_latency_ticks_delay_what_reaches_the_plant_by_whole_controller_ticks(latency, rate_hz):
    """Through `add_sensing`: the plant's actuation input is the controller's output of
    `latency_ticks` controller periods earlier (the initial ones zero), at every plant step."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import EventStatus

    b = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(b, 0.001)
    (robot,) = Parser(plant).AddModelsFromString(PENDULUM, "sdf")
    plant.Finalize()
    actuation, _, _ = add_sensing(b, plant, robot, Sensing(latency_ticks=latency), rate_hz)
    assert (actuation == plant.get_actuation_input_port(robot)) == (
        latency == 0
    )  # no delay block without latency
    counter = b.AddSystem(TickCounter(rate_hz))
    b.Connect(counter.get_output_port(), actuation)
    diagram = b.Build()
    sim = Simulator(diagram)
    seen = []

    def monitor(root):
        tau = plant.get_actuation_input_port(robot).Eval(plant.GetMyContextFromRoot(root))[0]
        seen.append(
            (
                root.get_time(),
                counter.get_output_port().Eval(counter.GetMyContextFromRoot(root))[0],
                tau,
            )
        )
        return EventStatus.Succeeded()

    sim.set_monitor(monitor)
    sim.AdvanceTo(0.1)
    t, k, tau = np.array(seen).T
    assert len(t) > 0.1 / 0.001 and k.max() >= 0.1 * rate_hz - 1  # every plant step, every tick
    assert np.array_equal(tau, np.maximum(k - latency, 0.0))


def test_defaults_add_nothing(robot):
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph

    b = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(b, 0.001)
    plant.Finalize()
    n_before = len(b.GetSystems())
    add_sensing(b, plant, plant.world_body().model_instance(), Sensing(), 400.0)
    assert len(b.GetSystems()) == n_before
    with pytest.raises(ValueError, match="sensing.torque_noise"):
        Sensing(torque_noise=-1.0).check()
