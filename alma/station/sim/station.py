"""The sim station: a discrete MultibodyPlant (SAP, 1 ms) + SceneGraph holding ANYmal+Jaco2,
the ground and the scenario's scene objects, exporting the ports of `ports.py`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.geometry import (
    Box,
    CollisionFilterDeclaration,
    HalfSpace,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    ProximityProperties,
    Role,
    RoleAssign,
)
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction
from pydrake.systems.framework import DiagramBuilder

from alma.estimation.estimation_config import uses_filter
from alma.robot.model import RobotModel, add_robot, load_robot_model
from alma.scenario_base import ScenarioError, resolve_model_file
from alma.station import ports
from alma.station.sim.door_latch import add_door_latches
from alma.station.sim.grasp import CAPTURE, GraspSpec, GripperCommandInput
from alma.station.sim.grasp_capture import GraspCapture
from alma.station.sim.imu_sensors import add_imu_sensors
from alma.station.sim.scene_models import needs_generated_model, scene_object_sdf
from alma.station.sim.sensing import add_sensing

if TYPE_CHECKING:  # the type alone: the station never imports the schema (issue 13)
    from alma.scenario import Scenario

GROUND_COLOUR = np.array([0.78, 0.78, 0.74, 1.0])


@dataclass
class SimStation:
    diagram: object  # the station Diagram, exporting the `ports` contract
    plant: object
    scene_graph: object
    robot: object  # ModelInstanceIndex of the robot
    model: RobotModel
    visualizer: object | None = None  # MeshcatVisualizer (illustration) when meshcat was given
    grasps: list = field(default_factory=list)  # GraspSpec of each grasped scene object (sim only)
    gripper_command: object = None  # GripperCommandInput: `ports.GRIPPER_COMMAND`, for the monitor


def make_sim_station(
    scenario: Scenario, meshcat=None, record_fps: float | None = None
) -> SimStation:
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(scenario.plant, builder)
    robot, urdf = add_robot(plant)
    _add_ground(plant, scenario.ground_friction)
    q0, X_WG0, gripper_frame = initial_robot_configuration(scenario)
    attached, grasps = [], []
    for i, obj in enumerate(scenario.scene_objects):
        try:
            attached += _add_scene_object(plant, robot, obj, X_WG0, gripper_frame, grasps)
        except RuntimeError as e:  # Drake's parser: a broken model file is the user's input
            raise ScenarioError(
                f"{scenario.name or 'scenario'}: scene_objects[{i}].file: cannot load "
                f"{obj.file!r}: {' '.join(str(e).split())[:300]}"
            ) from None
    plant.Finalize()
    model = RobotModel.from_plant(plant, robot, urdf)
    _set_robot_contact(plant, scene_graph, robot, scenario.ground_friction, attached)
    _set_default_robot_pose(plant, robot, model, q0)
    add_door_latches(builder, plant, scenario.scene_objects)  # a latched door's latch

    # measurement noise and actuation latency (scenario.sensing; none by default), and the
    # drives' speed limit (`drives`)
    carried = [g.object_body for g in grasps if g.free_body and g.engage_distance <= 0]
    actuation, state, torques = add_sensing(
        builder, plant, robot, scenario.sensing, scenario.controller.rate_hz, model, carried
    )
    builder.ExportInput(actuation, ports.ACTUATION)
    builder.ExportOutput(state, ports.ESTIMATED_STATE)
    builder.ExportOutput(torques, ports.MEASURED_JOINT_TORQUES)
    gripper_command = builder.AddSystem(GripperCommandInput())
    builder.ExportInput(gripper_command.GetInputPort("gripper_command"), ports.GRIPPER_COMMAND)
    if uses_filter(scenario):  # the raw sensors, for the state estimator
        e = scenario.estimation
        sensors = add_imu_sensors(builder, plant, robot, model, e.imu_spec(), seed=e.seed)
        for name in ports.SENSOR_OUTPUTS:
            builder.ExportOutput(sensors[name], name)
    captured = [
        g for g in grasps if g.engage_distance > 0
    ]  # the closing gripper pulls before the weld
    if captured:
        capture = builder.AddSystem(
            GraspCapture([(g.gripper_frame, g.object_frame) for g in captured], CAPTURE)
        )
        for k, g in enumerate(captured):
            g.capture = (capture, k)
        builder.Connect(plant.get_body_poses_output_port(), capture.GetInputPort("body_poses"))
        builder.Connect(
            plant.get_body_spatial_velocities_output_port(),
            capture.GetInputPort("body_spatial_velocities"),
        )
        builder.Connect(
            capture.GetOutputPort("spatial_forces"), plant.get_applied_spatial_force_input_port()
        )
        builder.ExportInput(
            capture.GetInputPort("applied_spatial_force"), ports.SIM_APPLIED_SPATIAL_FORCE
        )
    else:
        builder.ExportInput(
            plant.get_applied_spatial_force_input_port(), ports.SIM_APPLIED_SPATIAL_FORCE
        )
    builder.ExportOutput(plant.get_contact_results_output_port(), ports.SIM_CONTACT_RESULTS)
    builder.ExportOutput(scene_graph.get_query_output_port(), ports.SIM_QUERY_OBJECT)
    builder.ExportOutput(plant.get_reaction_forces_output_port(), ports.SIM_REACTION_FORCES)
    builder.ExportOutput(plant.get_body_poses_output_port(), ports.SIM_BODY_POSES)
    builder.ExportOutput(plant.get_state_output_port(robot), ports.SIM_TRUE_STATE)

    visualizer = None
    if meshcat is not None:
        fps = record_fps or scenario.outputs.record_fps
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams(publish_period=1.0 / fps)
        )
        MeshcatVisualizer.AddToBuilder(
            builder,
            scene_graph,
            meshcat,
            MeshcatVisualizerParams(
                role=Role.kProximity,
                prefix="collision",
                visible_by_default=False,
                publish_period=1.0 / fps,
            ),
        )
    diagram = builder.Build()
    diagram.set_name("station")
    return SimStation(
        diagram, plant, scene_graph, robot, model, visualizer, grasps, gripper_command
    )


def _add_ground(plant, mu: float) -> None:
    world = plant.world_body()
    plant.RegisterCollisionGeometry(
        world, RigidTransform(), HalfSpace(), "ground", CoulombFriction(mu, mu)
    )
    plant.RegisterVisualGeometry(
        world, RigidTransform([0, 0, -0.01]), Box(20, 20, 0.02), "ground", GROUND_COLOUR
    )


def _add_scene_object(
    plant, robot, obj, X_WG0: RigidTransform, gripper_frame: str, grasps: list
) -> list:
    """Adds one scene object; returns the bodies that touch the robot by design (attached).
    A grasp's weld constraint is appended to `grasps` (a `GraspSpec`)."""
    parser = Parser(plant, obj.name or None)
    parser.SetAutoRenaming(True)
    path = resolve_model_file(obj.file)
    if needs_generated_model(obj):  # a parametric door, or a mass override
        instances = parser.AddModelsFromString(scene_object_sdf(obj, path), "sdf")
    else:
        instances = parser.AddModels(str(path))
    X = RigidTransform(RollPitchYaw(np.radians(obj.rpy_deg)), obj.xyz)
    if obj.relative_to == "gripper":
        X = X_WG0 @ X
    body = plant.get_body(plant.GetBodyIndices(instances[0])[0])
    gripper = plant.GetFrameByName(gripper_frame, robot)
    if obj.attach == "world":
        plant.WeldFrames(plant.world_frame(), body.body_frame(), X)
    elif obj.attach == "gripper":
        plant.WeldFrames(gripper, body.body_frame(), X_WG0.inverse() @ X)
    else:
        plant.SetDefaultFloatingBaseBodyPose(body, X)
    if obj.grasp:
        if obj.grasp_frame:  # G welded onto a frame of the object (a handle)
            target = plant.GetFrameByName(obj.grasp_frame, instances[0])
            grasped, X_GB = target.body(), target.GetFixedPoseInBodyFrame()
            X_BG_gripper = gripper.GetFixedPoseInBodyFrame()
        else:  # at the initial relative pose
            target, grasped, X_GB = body.body_frame(), body, RigidTransform()
            X_BG_gripper = gripper.GetFixedPoseInBodyFrame() @ X_WG0.inverse() @ X
        cid = plant.AddWeldConstraint(gripper.body(), X_BG_gripper, grasped, X_GB)
        grasps.append(
            GraspSpec(
                obj.name,
                cid,
                gripper,
                target,
                grasped,
                instances[0],
                obj.grasp_engage_distance,
                obj.grasp_engage_angle,
                force_limit=obj.grip_force_limit,
                free_body=obj.attach == "free",
            )
        )
    touching = obj.attach == "gripper" or obj.grasp or obj.relative_to == "gripper"
    return [body] if touching else []


def initial_robot_configuration(scenario: Scenario):
    """The robot's q at t = 0 (nominal + overrides, yawed, `drop_height` above the ground),
    the gripper pose X_WG there and the gripper frame's name, from the robot-alone model."""
    plant, _, model = load_robot_model()
    pose = scenario.initial_pose
    q = model.q_nominal.copy()
    for name, value in pose.joint_positions.items():
        if name not in model.q_start:
            raise ValueError(f"initial_pose.joint_positions: unknown joint {name!r}")
        q[model.q_start[name]] = value
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    r = np.array(model.foot_sphere_center)
    lowest = min(
        plant.GetFrameByName(f).CalcPoseInWorld(context).multiply(r)[2] - model.foot_radius
        for f in model.foot_frames.values()
    )
    quat = RotationMatrix.MakeZRotation(pose.base_yaw).ToQuaternion()
    q[0:4] = [quat.w(), quat.x(), quat.y(), quat.z()]
    q[4:7] = [pose.base_xy[0], pose.base_xy[1], q[6] - lowest + pose.drop_height]
    plant.SetPositions(context, q)
    return (
        q,
        plant.GetFrameByName(model.gripper_frame).CalcPoseInWorld(context),
        model.gripper_frame,
    )


def _set_robot_contact(plant, scene_graph, robot, mu: float, attached=()) -> None:
    """Scenario friction on every robot collision geometry; no robot self-collision, and no
    collision between the robot and objects attached to it by design.

    Drake combines two friction coefficients as 2·μ1·μ2/(μ1+μ2), so giving the robot the
    ground's μ makes the scenario's μ the foot–ground friction exactly.
    """
    bodies = [plant.get_body(b) for b in plant.GetBodyIndices(robot)]
    geometries = plant.CollectRegisteredGeometries(bodies + list(attached))
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(geometries)
    )
    inspector = scene_graph.model_inspector()
    source = plant.get_source_id()
    for body in bodies:
        for gid in plant.GetCollisionGeometriesForBody(body):
            props = ProximityProperties(inspector.GetProximityProperties(gid))
            props.UpdateProperty("material", "coulomb_friction", CoulombFriction(mu, mu))
            scene_graph.AssignRole(source, gid, props, RoleAssign.kReplace)


def _set_default_robot_pose(plant, robot, model: RobotModel, q: np.ndarray) -> None:
    for name in model.joint_names:
        plant.GetJointByName(name, robot).set_default_angle(q[model.q_start[name]])
    quat = q[0:4] / np.linalg.norm(q[0:4])

    X_WB = RigidTransform(Quaternion(quat), q[4:7])
    plant.SetDefaultFloatingBaseBodyPose(plant.GetBodyByName(model.base_body, robot), X_WB)
