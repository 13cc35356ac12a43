"""The station's port contract: every port a station exports, by name.

The sim station (`station/sim.py`: MultibodyPlant + SceneGraph) and the LCM station
(`station/lcm.py`: the link to a robot, or to `alma robot-sim`) export exactly the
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

CONTROLLER_INPUTS = (ACTUATION,)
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

    def expected(self) -> dict[str, int]:
        return {
            ACTUATION: self.nu,
            ESTIMATED_STATE: self.nq + self.nv,
            MEASURED_JOINT_TORQUES: self.nu,
        }


def check_station(station, sizes: PortSizes) -> None:
    """Raises if `station` does not export the controller-facing contract with these sizes."""
    for name, size in sizes.expected().items():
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
