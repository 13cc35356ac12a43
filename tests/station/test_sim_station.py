"""The sim station exports the port contract and behaves like the robot on the ground."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.analysis import Simulator

from alma.scenario import load_scenario
from alma.station import ports
from alma.station.sim.station import make_sim_station


@pytest.fixture(scope="module")
def station():
    return make_sim_station(load_scenario("stand"))


def test_exports_the_port_contract(station):
    m = station.model
    ports.check_station(station.diagram, ports.PortSizes(m.nq, m.nv, m.n_joints))
    for name in ports.SIM_ONLY_INPUTS:
        assert station.diagram.HasInputPort(name)
    for name in ports.SIM_ONLY_OUTPUTS:
        assert station.diagram.HasOutputPort(name)
    with pytest.raises(ValueError, match="size"):
        ports.check_station(station.diagram, ports.PortSizes(m.nq, m.nv, 12))


def test_initial_pose_is_nominal_just_above_ground(station):
    m = station.model
    ctx = station.diagram.CreateDefaultContext()
    x = station.diagram.GetOutputPort(ports.ESTIMATED_STATE).Eval(ctx)
    assert np.allclose(x[m.joint_q_indices], m.nominal_joint_positions)
    plant_ctx = station.plant.GetMyContextFromRoot(ctx)
    lowest = (
        min(
            station.plant.GetFrameByName(f)
            .CalcPoseInWorld(plant_ctx)
            .multiply(np.array(m.foot_sphere_center))[2]
            for f in m.foot_frames.values()
        )
        - m.foot_radius
    )
    assert lowest == pytest.approx(0.005, abs=1e-9)


def _simulate(station, duration, tau, force=None):
    ctx = station.diagram.CreateDefaultContext()
    station.diagram.GetInputPort(ports.ACTUATION).FixValue(ctx, tau)
    if force is not None:
        station.diagram.GetInputPort(ports.SIM_APPLIED_SPATIAL_FORCE).FixValue(ctx, [force])
    sim = Simulator(station.diagram, ctx)
    sim.AdvanceTo(duration)
    return ctx


def test_unactuated_robot_lands_on_its_feet_then_collapses(station):
    m = station.model
    ctx = _simulate(station, 0.05, np.zeros(m.n_joints))
    contacts = station.diagram.GetOutputPort(ports.SIM_CONTACT_RESULTS).Eval(ctx)
    touching = set()
    for k in range(contacts.num_point_pair_contacts()):
        info = contacts.point_pair_contact_info(k)
        touching |= {
            station.plant.get_body(info.bodyA_index()).name(),
            station.plant.get_body(info.bodyB_index()).name(),
        }
    assert touching == set(m.foot_frames.values()) | {"world"}
    ctx = _simulate(station, 0.5, np.zeros(m.n_joints))
    x = station.diagram.GetOutputPort(ports.ESTIMATED_STATE).Eval(ctx)
    assert x[6] < 0.2  # without torques it collapses onto its belly
    measured = station.diagram.GetOutputPort(ports.MEASURED_JOINT_TORQUES).Eval(ctx)
    # zero commanded, zero produced, but by the drives' speed limiter (`drives`): the arm's
    # joints whipped past their limits by the fall are braked, within their effort limits
    legs = [m.actuator_index[j] for js in m.leg_joints.values() for j in js]
    assert np.allclose(measured[legs], 0)
    assert np.all(np.abs(measured) <= m.effort_limit)


def test_applied_spatial_force_pushes_the_base(station):
    m = station.model
    base = station.plant.GetBodyByName(m.base_body)
    push = ExternallyAppliedSpatialForce()
    push.body_index = base.index()
    push.F_Bq_W = SpatialForce(np.zeros(3), np.array([0.0, 400.0, 0.0]))
    ctx = _simulate(station, 0.15, np.zeros(m.n_joints), push)
    x = station.diagram.GetOutputPort(ports.ESTIMATED_STATE).Eval(ctx)
    assert x[5] > 0.02  # pushed sideways along +y


def test_measured_torques_are_the_applied_ones(station):
    m = station.model
    tau = np.linspace(-5, 5, m.n_joints)
    ctx = _simulate(station, 0.01, tau)
    measured = station.diagram.GetOutputPort(ports.MEASURED_JOINT_TORQUES).Eval(ctx)
    # what the drives produced: the command, but where their speed limiter brakes (the light
    # wrist, spun up by 5 N·m; `drives`)
    assert np.all(np.abs(measured) <= m.effort_limit)
    legs = [m.actuator_index[j] for js in m.leg_joints.values() for j in js]
    assert np.allclose(measured[legs], tau[legs])
