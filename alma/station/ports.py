"""The station's port contract: every port a station exports, by name.

The sim station (`station/sim/station.py`: MultibodyPlant + SceneGraph) and the LCM station
(`station/lcm/station.py`: the link to a robot, or to `alma robot-sim`) export exactly the
controller-facing ports below with the same sizes, so one function builds the controller
diagram against either. Sim-only ports (`sim_*`) exist for disturbances and evaluation, as
the LCM station has its `lcm_*` extras (`station/lcm.py`); controllers never read them.
"""

from __future__ import annotations

from dataclasses import dataclass

# Controller-facing ports (sim and hardware alike).
ACTUATION = "actuation"  # input: τ (18) in RobotModel.joint_names order, N·m
ESTIMATED_STATE = "estimated_state"  # output: [q (25); v (24)], Drake's floating-base layout
MEASURED_JOINT_TORQUES = "measured_joint_torques"  # output: τ_meas (18), N·m
# input: (1) the gripper, 0 closed / 1 open (unconnected: closed). The sim releases its grasp
# weld on open (`sim/grasp.py`); the LCM station sends it as `joint_command_t.gripper`.
GRIPPER_COMMAND = "gripper_command"
GRIPPER_CLOSED, GRIPPER_OPEN = 0, 1  # its values

# The robot's raw sensors (the sim station exports them when the scenario's estimation is a
# `!Filter`, the state estimator's inputs; `alma/station/imu_sensors.py`).
MEASURED_IMU = "measured_imu"  # output: [f_S (3) m/s²; ω_S (3) rad/s], IMU frame
MEASURED_JOINT_POSITIONS = "measured_joint_positions"  # output: encoders (n_joints), rad
MEASURED_JOINT_VELOCITIES = "measured_joint_velocities"  # output: (n_joints), rad/s
SENSOR_OUTPUTS = (MEASURED_IMU, MEASURED_JOINT_POSITIONS, MEASURED_JOINT_VELOCITIES)

# Sim-only ports: disturbances and ground truth, never read by a controller.
SIM_APPLIED_SPATIAL_FORCE = (
    "sim_applied_spatial_force"  # input: list of ExternallyAppliedSpatialForce
)
SIM_CONTACT_RESULTS = "sim_contact_results"  # output: ContactResults (evaluation only)
SIM_QUERY_OBJECT = "sim_query_object"  # output: SceneGraph QueryObject (visualisation only)
SIM_REACTION_FORCES = "sim_reaction_forces"  # output: joint reaction forces (evaluation only)
SIM_BODY_POSES = "sim_body_poses"  # output: body poses (evaluation only)
SIM_TRUE_STATE = (
    "sim_true_state"  # output: the robot's true [q; v], before sensing (evaluation only)
)

CONTROLLER_INPUTS = (ACTUATION, GRIPPER_COMMAND)
CONTROLLER_OUTPUTS = (ESTIMATED_STATE, MEASURED_JOINT_TORQUES)
SIM_ONLY_INPUTS = (SIM_APPLIED_SPATIAL_FORCE,)
SIM_ONLY_OUTPUTS = (
    SIM_CONTACT_RESULTS,
    SIM_QUERY_OBJECT,
    SIM_REACTION_FORCES,
    SIM_BODY_POSES,
    SIM_TRUE_STATE,
)


@dataclass(frozen=True)
class PortSizes:
    """Vector sizes of the controller-facing ports for a robot."""

    nq: int
    nv: int
    nu: int

    def expected(self, sensors: bool = False) -> dict[str, int]:
        out = {
            ACTUATION: self.nu,
            GRIPPER_COMMAND: 1,
            ESTIMATED_STATE: self.nq + self.nv,
            MEASURED_JOINT_TORQUES: self.nu,
        }
        if sensors:
            out.update(
                {
                    MEASURED_IMU: 6,
                    MEASURED_JOINT_POSITIONS: self.nu,
                    MEASURED_JOINT_VELOCITIES: self.nu,
                }
            )
        return out


def check_station(station, sizes: PortSizes, sensors: bool = False) -> None:
    """Raises if `station` does not export the controller-facing contract with these sizes
    (with `sensors`, the raw sensors' ports too)."""
    for name, size in sizes.expected(sensors).items():
        if name in CONTROLLER_INPUTS:
            if not station.HasInputPort(name):
                raise ValueError(f"station lacks input port {name!r}")
            port = station.GetInputPort(name)
        else:
            if not station.HasOutputPort(name):
                raise ValueError(f"station lacks output port {name!r}")
            port = station.GetOutputPort(name)
        if port.size() != size:
            raise ValueError(f"station port {name!r} has size {port.size()}, expected {size}")
