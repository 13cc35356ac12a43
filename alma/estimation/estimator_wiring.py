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

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, ZeroOrderHold

from alma.estimation.estimation_config import ESTIMATOR_CONTACT
from alma.estimation.estimator_system import FEET, StateEstimator
from alma.station import ports
from alma.station.sim.station import initial_robot_configuration

EXTRA_OUTPUTS = {
    "covariance_diagonal": "estimator_covariance_diagonal",
    "estimator_status": "estimator_status",
    "foot_force_z": "estimator_foot_force_z",
}
SIM_SENSED_STATE = "sim_sensed_state"


def with_estimator(scenario, station):
    """`station` (a SimStation) whose diagram is wrapped with the estimator (module docstring)."""

    inner = station.diagram
    ports.check_station(
        inner,
        ports.PortSizes(station.model.nq, station.model.nv, station.model.n_joints),
        sensors=True,
    )
    b = DiagramBuilder()
    b.AddNamedSystem("sim_station", inner)
    q0 = initial_robot_configuration(scenario)[0]
    e = scenario.estimation
    est = b.AddSystem(
        StateEstimator(
            station.model, q0, e.estimator_config(scenario.controller.rate_hz), e.backend
        )
    )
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


# what `log_estimator` logs: name -> the station-with-estimator's port (the contact schedule apart)
LOGGED = {
    "status": "estimator_status",
    "imu": ports.MEASURED_IMU,
    "q_j": ports.MEASURED_JOINT_POSITIONS,
    "qd_j": ports.MEASURED_JOINT_VELOCITIES,
    "tau": ports.MEASURED_JOINT_TORQUES,
    "estimate": ports.ESTIMATED_STATE,
}


def log_estimator(builder, station_diagram, contact_port, period: float) -> dict:
    """VectorLogSinks (400 Hz) of the estimator's status, of its estimate and of every input it
    ticks on, as its update at t_k reads them: each through a ZeroOrderHold sampled at t_k (the
    same discrete update), logged at t_{k+1}. (A log alone publishes before the updates at t_k,
    and at a plant step's time the plant's state moves in between.)"""

    sources = {name: station_diagram.GetOutputPort(port) for name, port in LOGGED.items()}
    if contact_port is not None:
        sources["contact_state"] = contact_port
    logs = {}
    for name, port in sources.items():
        zoh = builder.AddNamedSystem(f"estimator_{name}_hold", ZeroOrderHold(period, port.size()))
        builder.Connect(port, zoh.get_input_port())
        logs[name] = LogVectorOutput(zoh.get_output_port(), builder, period)
        logs[name].set_name(f"estimator_{name}_log")
    return logs


def replay_closed_loop(built, context, backend: str | None = None):
    """The run's estimator inputs (`built.estimator_logs`) through a fresh `EstimatorPipeline`:
    (times t_k, the replayed [q; v] of each tick (T, nq + nv), the estimate the loop's tick gave),
    from tick 1 (tick 0 is the initial estimate). The tick at t_k uses the contact schedule of
    t_{k−1}, as the system does."""

    system = _estimator_of(built)
    pipe = (
        system.pipeline
        if backend is None or backend == system.pipeline.backend
        else type(system.pipeline)(built.station.model, system.config, backend)
    )
    logs = {k: v.FindLog(context) for k, v in built.estimator_logs.items()}
    t = logs["imu"].sample_times()[:-1]  # the hold's log at t_{k+1} shows its sample of t_k
    data = {k: log.data().T[1:] for k, log in logs.items()}  # row k: what the update at t_k read
    contact = {k: log.data().T for k, log in logs.items()}.get(
        "contact_state"
    )  # row k: the sample of t_{k−1}
    memory = system.initial_memory.copy()
    states = []
    for k in range(1, t.size):
        s = contact[k, :FEET] if contact is not None else np.ones(FEET)
        memory, out, _ = pipe.step(
            memory,
            t[k],
            data["imu"][k],
            data["q_j"][k],
            data["qd_j"][k],
            data["tau"][k],
            np.where(np.isfinite(s), s, 0.0),
        )
        states.append(out.state)
    return t[1:], np.array(states), data["estimate"][1 : t.size]


def _estimator_of(built):

    for system in built.station.diagram.GetSystems():
        if isinstance(system, StateEstimator):
            return system
    raise ValueError("this run has no state estimator (estimation: !TrueState)")
