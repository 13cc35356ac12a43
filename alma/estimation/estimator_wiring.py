"""The station with the state estimator in the loop (`estimation: !Filter`).

`with_estimator(scenario, station)` wraps the sim station's diagram with `StateEstimator` on its
raw sensors (`measured_imu`, `measured_joint_positions`, `measured_joint_velocities`,
`measured_joint_torques`): the wrapper exports every port of the station under the same name,
except `estimated_state`, which is now the filter's estimate, so every controller-side system
(the WBC, the planner, the manipulation blocks) reads the estimate through the one port
contract. Extras: the input `estimator_contact_state` (the planner's `contact_state`, which
`alma.diagram.build` connects) and the outputs `estimator_covariance_diagonal`,
`estimator_status`, `estimator_foot_force_z`, and `sim_sensed_state` (the station's own
`estimated_state`: the plant's state plus `sensing` noise, sim only). The true state stays
`sim_true_state`.
"""

from __future__ import annotations

from dataclasses import replace

from pydrake.systems.framework import DiagramBuilder

from alma.estimation.estimation_config import ESTIMATOR_CONTACT
from alma.station import ports

EXTRA_OUTPUTS = {"covariance_diagonal": "estimator_covariance_diagonal", "estimator_status": "estimator_status",
                 "foot_force_z": "estimator_foot_force_z"}
SIM_SENSED_STATE = "sim_sensed_state"


def with_estimator(scenario, station):
    """`station` (a SimStation) whose diagram is wrapped with the estimator (module docstring)."""
    from alma.estimation.estimator_system import StateEstimator
    from alma.station.sim import initial_robot_configuration

    inner = station.diagram
    ports.check_station(inner, ports.PortSizes(station.model.nq, station.model.nv, station.model.n_joints),
                        sensors=True)
    b = DiagramBuilder()
    b.AddNamedSystem("sim_station", inner)
    q0 = initial_robot_configuration(scenario)[0]
    e = scenario.estimation
    est = b.AddSystem(StateEstimator(station.model, q0, e.estimator_config(scenario.controller.rate_hz), e.backend))
    for name in ports.SENSOR_OUTPUTS + (ports.MEASURED_JOINT_TORQUES,):
        b.Connect(inner.GetOutputPort(name), est.GetInputPort(name))
    for i in range(inner.num_input_ports()):
        port = inner.get_input_port(i)
        b.ExportInput(port, port.get_name())
    for i in range(inner.num_output_ports()):
        port = inner.get_output_port(i)
        name = port.get_name()
        b.ExportOutput(port, SIM_SENSED_STATE if name == ports.ESTIMATED_STATE else name)
    b.ExportOutput(est.GetOutputPort("estimated_state"), ports.ESTIMATED_STATE)
    for name, exported in EXTRA_OUTPUTS.items():
        b.ExportOutput(est.GetOutputPort(name), exported)
    b.ExportInput(est.GetInputPort("contact_state"), ESTIMATOR_CONTACT)
    diagram = b.Build()
    diagram.set_name("station")
    return replace(station, diagram=diagram)
