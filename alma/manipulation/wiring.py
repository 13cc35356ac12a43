"""The manipulation systems of a scenario, added to the diagram `alma.diagram.build` makes.

`add_manipulation` (before the reference source's ports are connected) adds:

- `gripper:` a `GripperReference`, which then owns the WBC's `gripper_ref`,
  `gripper_wrench_ref` and `gripper_mode` inputs (`Manipulation.owned`); and a
  `ContactStateMerge`, which owns `contact_state`: the gripper counts as in contact while it is
  in wrench mode (the paper's support Jacobian "updated to include the arm");
- `contact_estimation:` a `ContactForceEstimator` on the station's measured joint torques and
  state (with the contact state the WBC uses), plus — sim only, for evaluation — the
  ground-truth `FootContactForceMeter`;
- `force_walking:` a `ForceTriggeredWalking` on the estimated gripper force;
- `door_opening:` a `DoorOpening` behaviour told the handle's pose;
- `box_delivery:` a `BoxDelivery` behaviour told the box's grasp pose, driving the gripper
  reference's twist and frame, the walker's enable and the station's `gripper_command`;
- `human:` (sim only) a `HumanPuller` on a scene object;
- pose logs of the scene objects' bodies (sim only, evaluation).

`Manipulation.connect_references(references)` then connects the reference source's contact state
and, for a `LocomotionPlanner`, the base velocity and gait commands of the walking behaviours.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import LeafSystem
from pydrake.systems.primitives import LogVectorOutput

from alma.control.references import GRIPPER_WRENCH
from alma.manipulation.box_delivery import BoxDelivery
from alma.manipulation.config import (
    ContactEstimationConfig,
    GripperReferenceConfig,
    manipulation_problems,
)
from alma.manipulation.contact_estimation import ContactForceEstimator
from alma.manipulation.door import DoorOpening
from alma.manipulation.force_walking import ForceTriggeredWalking
from alma.manipulation.gripper_reference import GripperReference
from alma.manipulation.gripper_trajectory import GripperTrajectory
from alma.station import ports
from alma.station.sim.ground_truth import BodyPoseMeter, FootContactForceMeter
from alma.station.sim.human import HumanPuller

GRIPPER_PORTS = ("gripper_ref", "gripper_wrench_ref", "gripper_mode")


class ContactStateMerge(LeafSystem):
    """`contact_state` (5) = the input `contact_state` (unconnected: four feet down, gripper free)
    with the gripper flag set while `gripper_mode` is wrench."""

    def __init__(self):
        super().__init__()
        self.set_name("contact_state_merge")
        self._contact = self.DeclareVectorInputPort("contact_state", 5)
        self._mode = self.DeclareVectorInputPort("gripper_mode", 1)
        self.DeclareVectorOutputPort("contact_state", 5, self._calc)

    def _calc(self, context, out):
        c = (
            np.array(self._contact.Eval(context))
            if self._contact.HasValue(context)
            else np.array([1.0, 1, 1, 1, 0])
        )
        if (
            self._mode.HasValue(context)
            and round(float(self._mode.Eval(context)[0])) == GRIPPER_WRENCH
        ):
            c[4] = 1.0
        out.SetFromVector(c)


@dataclass
class Manipulation:
    owned: set = field(default_factory=set)  # controller inputs these systems drive
    gripper: object = None
    merge: object = None
    estimator: object = None
    walker: object = None
    door: object = None
    box: object = None
    box_instance: object = None  # ModelInstanceIndex of the box (sim only, evaluation)
    human: object = None
    human_object: str = ""
    force_sources: list = field(default_factory=list)  # spatial-force output ports (sim only)
    builder: object = None
    station: object = None
    period: float = 0.0025
    logs: dict = field(default_factory=dict)  # VectorLogSinks by name, merged into `Built.logs`

    def connect_references(self, references, logs: dict) -> None:
        """The reference source's contact state into the merge; the walking behaviours' commands
        into a `LocomotionPlanner`."""
        b = self.builder
        if (
            self.merge is not None
            and references is not None
            and references.HasOutputPort("contact_state")
        ):
            b.Connect(
                references.GetOutputPort("contact_state"), self.merge.GetInputPort("contact_state")
            )
        drivers = [s for s in (self.walker, self.door) if s is not None]
        if drivers:  # (one at most, with a locomotion planner: `manipulation_problems`)
            for name in ("base_velocity_command", "gait_command"):
                b.Connect(drivers[0].GetOutputPort(name), references.GetInputPort(name))
        if self.merge is not None:
            logs["contact_state"] = _log(
                b, self.merge.GetOutputPort("contact_state"), self.period, "contact_state"
            )


def gripper_trajectory(config: GripperReferenceConfig) -> GripperTrajectory | None:
    """The planned trajectory of a `gripper:` block (None without waypoints)."""
    if not config.waypoints:
        return None
    return GripperTrajectory.from_waypoints(
        config.waypoints, config.waypoints_frame, config.waypoints_relative
    )


def make_gripper_reference(
    config: GripperReferenceConfig, rate_hz: float, robot=None
) -> GripperReference:
    return GripperReference(
        rate_hz, frame=config.frame, trajectory=gripper_trajectory(config), robot=robot
    )


def make_contact_estimator(
    config: ContactEstimationConfig, plant_time_step: float, mass_scales: dict | None = None
) -> ContactForceEstimator:
    """`rate_hz` 0: the plant's step (1/time_step)."""
    rate = config.rate_hz if config.rate_hz > 0 else 1.0 / plant_time_step
    return ContactForceEstimator(
        rate, config.gain, tuple(config.contacts), config.always_gripper, mass_scales
    )


def _log(builder, port, period, name):
    log = LogVectorOutput(port, builder, period)
    log.set_name(f"{name}_log")
    return log


def add_manipulation(
    builder,
    scenario,
    station,
    controller,
    period: float,
    gait_names=None,
    mass_scales: dict | None = None,
    robot=None,
) -> Manipulation:
    """Adds the scenario's manipulation systems (see the module docstring); their logs are in
    `Manipulation.logs`. `gait_names`: the planner's (for the walking behaviours' gait commands);
    `mass_scales`: the controller side's model errors (`diagram.controller_mass_scales`);
    `robot`: the diagram's one (plant, instance, RobotModel) of the controller side."""
    problems = manipulation_problems(scenario)  # the one statement of the blocks' rules
    if problems:
        raise ValueError("; ".join(f"{where}: {why}" for where, why in problems))
    m = Manipulation(builder=builder, station=station, period=period)
    state = station.diagram.GetOutputPort(ports.ESTIMATED_STATE)
    plant = station.plant
    if scenario.gripper is not None:
        m.gripper = builder.AddSystem(
            make_gripper_reference(scenario.gripper, scenario.controller.rate_hz, robot)
        )
        builder.Connect(state, m.gripper.GetInputPort("estimated_state"))
        for name in GRIPPER_PORTS:
            builder.Connect(m.gripper.GetOutputPort(name), controller.GetInputPort(name))
            m.logs[name] = _log(builder, m.gripper.GetOutputPort(name), period, name)
        m.merge = builder.AddSystem(ContactStateMerge())
        builder.Connect(
            m.gripper.GetOutputPort("gripper_mode"), m.merge.GetInputPort("gripper_mode")
        )
        builder.Connect(
            m.merge.GetOutputPort("contact_state"), controller.GetInputPort("contact_state")
        )
        m.owned = set(GRIPPER_PORTS) | {"contact_state"}
    if scenario.contact_estimation is not None:
        m.estimator = builder.AddSystem(
            make_contact_estimator(
                scenario.contact_estimation, scenario.plant.time_step, mass_scales
            )
        )
        builder.Connect(state, m.estimator.GetInputPort("estimated_state"))
        builder.Connect(
            station.diagram.GetOutputPort(ports.MEASURED_JOINT_TORQUES),
            m.estimator.GetInputPort("measured_joint_torques"),
        )
        if m.merge is not None and scenario.contact_estimation.use_contact_state:
            builder.Connect(
                m.merge.GetOutputPort("contact_state"), m.estimator.GetInputPort("contact_state")
            )
        m.logs["estimated_contact_forces"] = _log(
            builder, m.estimator.GetOutputPort("contact_forces"), period, "estimated_contact_forces"
        )
        if plant is not None:
            feet = builder.AddSystem(FootContactForceMeter(plant, station.model, station.robot))
            builder.Connect(
                station.diagram.GetOutputPort(ports.SIM_CONTACT_RESULTS),
                feet.GetInputPort("contact_results"),
            )
            m.logs["true_foot_forces"] = _log(
                builder, feet.GetOutputPort("foot_forces"), period, "true_foot_forces"
            )
    if scenario.force_walking is not None:
        m.walker = builder.AddSystem(
            ForceTriggeredWalking(scenario.force_walking, gait_names, robot)
        )
        builder.Connect(
            m.estimator.GetOutputPort("contact_forces"), m.walker.GetInputPort("contact_forces")
        )
        builder.Connect(state, m.walker.GetInputPort("estimated_state"))
        m.logs["force_walking_status"] = _log(
            builder, m.walker.GetOutputPort("status"), period, "force_walking_status"
        )
        m.logs["base_velocity_command"] = _log(
            builder,
            m.walker.GetOutputPort("base_velocity_command"),
            period,
            "base_velocity_command",
        )
    if scenario.door_opening is not None:
        m.door = builder.AddSystem(
            DoorOpening(scenario.door_opening, handle_pose(scenario, station), gait_names, robot)
        )
        builder.Connect(state, m.door.GetInputPort("estimated_state"))
        builder.Connect(m.gripper.GetOutputPort("gripper_ref"), m.door.GetInputPort("gripper_ref"))
        for src, dst in (
            ("twist_command", "twist_command"),
            ("mode_command", "mode_command"),
            ("wrench_command", "wrench_command"),
        ):
            builder.Connect(m.door.GetOutputPort(src), m.gripper.GetInputPort(dst))
        m.logs["door_status"] = _log(builder, m.door.GetOutputPort("status"), period, "door_status")
        m.logs["base_velocity_command"] = _log(
            builder, m.door.GetOutputPort("base_velocity_command"), period, "base_velocity_command"
        )
    if scenario.box_delivery is not None:
        _add_box_delivery(m, builder, scenario, station, state, robot)
    elif m.door is not None and station.diagram.HasInputPort(ports.GRIPPER_COMMAND):
        builder.Connect(
            m.door.GetOutputPort("gripper_command"),
            station.diagram.GetInputPort(ports.GRIPPER_COMMAND),
        )
    if plant is not None:
        _add_sim_parts(m, builder, scenario, station, period)
    return m


def _add_box_delivery(m: Manipulation, builder, scenario, station, state, robot) -> None:
    c = scenario.box_delivery
    plant = station.plant
    if plant is not None and not plant.HasFrameNamed(c.grasp_frame, _instance(plant, c.box)):
        raise ValueError(f"box_delivery.grasp_frame: no frame {c.grasp_frame!r} in {c.box!r}")
    m.box = builder.AddSystem(BoxDelivery(c, frame_pose(station, c.box, c.grasp_frame), robot))
    builder.Connect(state, m.box.GetInputPort("estimated_state"))
    builder.Connect(m.gripper.GetOutputPort("gripper_ref"), m.box.GetInputPort("gripper_ref"))
    for name in ("twist_command", "frame_command"):
        builder.Connect(m.box.GetOutputPort(name), m.gripper.GetInputPort(name))
    builder.Connect(m.walker.GetOutputPort("status"), m.box.GetInputPort("walker_status"))
    builder.Connect(m.box.GetOutputPort("walk_enable"), m.walker.GetInputPort("enable"))
    builder.Connect(
        m.box.GetOutputPort("gripper_command"), station.diagram.GetInputPort(ports.GRIPPER_COMMAND)
    )
    m.logs["box_status"] = _log(builder, m.box.GetOutputPort("status"), m.period, "box_status")
    if station.plant is not None:
        m.box_instance = _instance(station.plant, c.box)


def frame_pose(station, name: str, frame: str) -> RigidTransform:
    """X_WF of a scene object's frame as placed in the scene (at rest): what a behaviour is told."""
    if station.plant is None:
        raise ValueError(f"{name}: no simulated scene to read the {frame!r} frame's pose from")
    plant = station.plant
    return plant.GetFrameByName(frame, _instance(plant, name)).CalcPoseInWorld(
        plant.CreateDefaultContext()
    )


def handle_pose(scenario, station):
    """X_WH, the handle's grasp frame as placed in the scene: what the behaviour is told."""
    c = scenario.door_opening
    if c.handle_pose:
        if len(c.handle_pose) != 6:
            raise ValueError("door_opening.handle_pose: needs [x, y, z, roll, pitch, yaw (deg)]")
        return RigidTransform(RollPitchYaw(np.radians(c.handle_pose[3:])), c.handle_pose[:3])
    if station.plant is None:
        raise ValueError("door_opening: give handle_pose (no simulated scene to read it from)")
    return frame_pose(station, c.door, c.handle_frame)


def _instance(plant, name: str):
    for i in range(plant.num_model_instances()):
        if plant.GetModelInstanceName(ModelInstanceIndex(i)).startswith(f"{name}::"):
            return ModelInstanceIndex(i)
    raise ValueError(f"no scene object named {name!r}")


def _add_sim_parts(m: Manipulation, builder, scenario, station, period: float) -> None:
    plant = station.plant
    if scenario.human is not None:
        instance = _instance(plant, scenario.human.object)
        body = plant.get_body(plant.GetBodyIndices(instance)[0])
        m.human = builder.AddSystem(HumanPuller(plant, body, scenario.human))
        m.human_object = scenario.human.object
        builder.Connect(
            station.diagram.GetOutputPort(ports.SIM_BODY_POSES), m.human.GetInputPort("body_poses")
        )
        m.force_sources.append(m.human.GetOutputPort("spatial_forces"))
        m.logs["human"] = _log(builder, m.human.GetOutputPort("hand"), period, "human")

    for obj in scenario.scene_objects:
        instance = _instance(plant, obj.name)
        bodies = [plant.get_body(b) for b in plant.GetBodyIndices(instance)]
        meter = builder.AddSystem(BodyPoseMeter(plant, bodies))
        meter.set_name(f"pose_meter_{obj.name}")
        builder.Connect(
            station.diagram.GetOutputPort(ports.SIM_BODY_POSES), meter.GetInputPort("body_poses")
        )
        m.logs[f"object_poses_{obj.name}"] = _log(
            builder, meter.GetOutputPort("poses"), period, f"object_poses_{obj.name}"
        )
