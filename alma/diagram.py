"""One place builds the diagram: station (sim or lcm) + controller, wired by the port contract."""

from __future__ import annotations

from dataclasses import dataclass, field

from pydrake.multibody.plant import ExternallyAppliedSpatialForceMultiplexer
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from alma.control.joint_pd import JointPdController
from alma.control.reference_source import ScriptedReferences
from alma.control.references import PORT_SIZES
from alma.control.wbc import model_mass_scales
from alma.control.wbc_system import ESTIMATOR_STATUS, WholeBodyController
from alma.estimation.estimation_config import ESTIMATOR_CONTACT, uses_filter
from alma.estimation.estimator_wiring import log_estimator, with_estimator
from alma.manipulation.pose_integration import frame_index
from alma.manipulation.wiring import add_manipulation
from alma.planning.gamepad import GamepadCommand
from alma.planning.reach_governor import add_reach_governor
from alma.planning.system import OUTPUTS, LocomotionPlanner
from alma.robot.model import load_robot_model
from alma.scenario import JointPd, PassiveController, Scenario, Wbc
from alma.station import ports
from alma.station.lcm.station import connect_controller_status, make_lcm_station
from alma.station.sim.disturbances import PushGenerator
from alma.station.sim.grasp import GraspMonitor
from alma.station.sim.measure import CenterOfPressureMeter, GraspWrenchMeter
from alma.station.sim.station import SimStation, make_sim_station
from alma.viz.overlays import LocomotionOverlay


@dataclass
class Built:
    diagram: object
    station: SimStation
    controller: object
    state_log: object  # VectorLogSink of the estimated state
    torque_log: object  # VectorLogSink of the commanded (applied) torques, at the controller rate
    logs: dict = field(default_factory=dict)  # more VectorLogSinks by name (references, WBC status)
    references: object = None  # the reference source, when the scenario scripts references
    manipulation: object = None  # `alma.manipulation.wiring.Manipulation`, with manipulation blocks
    monitors: list = field(
        default_factory=list
    )  # Simulator monitors (sim-only grasps); `alma.run` installs them
    true_state_log: object = (
        None  # VectorLogSink of the simulated robot's true state (sim, noisy sensing)
    )
    demand_log: object = (
        None  # VectorLogSink of the controller's τ_d before its clamp (`torque_demand`)
    )
    robot: object = (
        None  # the controller side's (plant, instance, RobotModel): one per diagram, injected
    )
    # `!Filter`: VectorLogSinks of the estimator's status and inputs (`estimator_wiring`)
    estimator_logs: dict = field(default_factory=dict)

    @property
    def judged_state_log(self):
        """The log the metrics judge a run on: the simulated truth whenever the simulator has it
        (with noiseless sensing `estimated_state` is that truth), else the estimate (LCM)."""
        return self.true_state_log if self.true_state_log is not None else self.state_log

    @property
    def metrics_state(self) -> str:
        """Which state `judged_state_log` holds: "true" or "estimated"."""
        return "true" if self.station.plant is not None else "estimated"


def make_controller(scenario: Scenario, model):
    c = scenario.controller
    if isinstance(c, JointPd):
        return JointPdController(c)
    if isinstance(c, Wbc):
        return WholeBodyController(c)
    if isinstance(c, PassiveController):
        source = ConstantVectorSource([0.0] * model.n_joints)
        source.set_name("passive_controller")
        return source
    raise ValueError(f"controller type {type(c).__name__} is not supported")


def controller_mass_scales(scenario: Scenario) -> dict | None:
    """The controller side's model errors: per-body mass factors drawn from the WBC's
    `model_mass_error` / `model_mass_seed` (None: exact). Every controller-side system with a model
    of the robot takes these (the WBC and its payload identification draw the same from the same
    config), so a campaign trial's model errors reach the planner's touchdown observer and the
    contact-force estimator too."""
    if not isinstance(scenario.controller, Wbc):
        return None

    return model_mass_scales(load_robot_model()[0], scenario.controller)  # (the cached model)


def build(
    scenario: Scenario, backend: str | None = None, meshcat=None, gamepad: bool = False, lcm=None
) -> Built:
    """The scenario's diagram on the `backend` station ("sim" or "lcm"; default: the scenario's).
    `lcm`: the DrakeLcm the lcm station talks on (default: one on `scenario.lcm.url`)."""
    backend = backend or scenario.backend
    robot = load_robot_model()  # the controller side's one model of the robot, injected below
    builder = DiagramBuilder()
    station = _make_station(scenario, backend, meshcat, lcm)
    if uses_filter(scenario):  # the state estimator between the raw sensors and the controllers
        station = with_estimator(scenario, station)
    builder.AddNamedSystem("station", station.diagram)
    ports.check_station(
        station.diagram, ports.PortSizes(station.model.nq, station.model.nv, station.model.n_joints)
    )
    controller = builder.AddSystem(make_controller(scenario, station.model))
    if controller.HasInputPort(ports.MEASURED_JOINT_TORQUES) and station.diagram.HasOutputPort(
        ports.MEASURED_JOINT_TORQUES
    ):
        builder.Connect(
            station.diagram.GetOutputPort(ports.MEASURED_JOINT_TORQUES),
            controller.GetInputPort(ports.MEASURED_JOINT_TORQUES),
        )
    if controller.HasInputPort("estimated_state"):
        builder.Connect(
            station.diagram.GetOutputPort(ports.ESTIMATED_STATE),
            controller.GetInputPort("estimated_state"),
        )
    torque_port = (
        controller.GetOutputPort("actuation")
        if controller.HasOutputPort("actuation")
        else controller.get_output_port(0)
    )
    builder.Connect(torque_port, station.diagram.GetInputPort(ports.ACTUATION))
    period = 1.0 / scenario.controller.rate_hz
    logs, references, manip = {}, None, None
    if isinstance(scenario.controller, Wbc):
        references, logs, manip = _wire_wbc(
            builder, scenario, station, controller, period, robot, meshcat, gamepad
        )
    estimator_logs = {}
    if uses_filter(scenario):
        contact = (
            references.GetOutputPort("contact_state")
            if references is not None and references.HasOutputPort("contact_state")
            else None
        )
        if contact is not None:
            builder.Connect(contact, station.diagram.GetInputPort(ESTIMATOR_CONTACT))
        estimator_logs = log_estimator(builder, station.diagram, contact, period)
        if controller.HasInputPort(ESTIMATOR_STATUS):  # a diverged filter engages its fallback
            builder.Connect(
                station.diagram.GetOutputPort(ESTIMATOR_STATUS),
                controller.GetInputPort(ESTIMATOR_STATUS),
            )
    if backend == "lcm":
        connect_controller_status(builder, station, controller)
    forces = list(manip.force_sources) if manip is not None else []  # sim only: the human's pull
    if scenario.pushes and station.plant is not None:  # sim only: robot-sim applies them over LCM
        pusher = builder.AddSystem(PushGenerator(station.plant, scenario.pushes))
        forces.append(pusher.GetOutputPort("spatial_forces"))
    _connect_applied_forces(builder, station, forces)
    monitors = []
    if getattr(station, "grasps", None) and any(
        g.engage_distance > 0 or g.force_limit > 0 for g in station.grasps
    ):
        monitors.append(
            GraspMonitor(station.plant, station.grasps, command=station.gripper_command)
        )
    for obj in scenario.scene_objects:
        if (
            obj.attach == "world"
            and obj.grasp
            and not obj.grasp_frame
            and station.plant is not None
        ):  # a rigid handle
            logs[f"grasp_wrench_{obj.name}"] = _grasp_meter(builder, station, obj, period)
    state_log = LogVectorOutput(
        station.diagram.GetOutputPort(ports.ESTIMATED_STATE), builder, period
    )
    state_log.set_name("state_log")
    true_log = None
    noisy = scenario.sensing.noisy or uses_filter(scenario)
    if noisy and station.diagram.HasOutputPort(ports.SIM_TRUE_STATE):  # truth ≠ estimate
        true_log = LogVectorOutput(
            station.diagram.GetOutputPort(ports.SIM_TRUE_STATE), builder, period
        )
        true_log.set_name("true_state_log")
    torque_log = LogVectorOutput(torque_port, builder, period)
    torque_log.set_name("torque_log")
    demand_log = None
    if controller.HasOutputPort("torque_demand"):
        demand_log = LogVectorOutput(controller.GetOutputPort("torque_demand"), builder, period)
        demand_log.set_name("torque_demand_log")
    if (
        scenario.locomotion is not None and station.plant is not None
    ):  # the physical ZMP, beside the plan
        logs["cop"] = _cop_meter(builder, station, period)
    diagram = builder.Build()
    diagram.set_name(scenario.name or "alma")
    return Built(
        diagram,
        station,
        controller,
        state_log,
        torque_log,
        logs,
        references,
        manip,
        monitors,
        true_log,
        demand_log,
        robot,
        estimator_logs,
    )


def _connect_applied_forces(builder, station, sources) -> None:
    """The sim-only applied-force sources (pushes, the human) into the station's one port."""
    if not sources:
        return
    port = station.diagram.GetInputPort(ports.SIM_APPLIED_SPATIAL_FORCE)
    if len(sources) == 1:
        builder.Connect(sources[0], port)
        return

    mux = builder.AddSystem(ExternallyAppliedSpatialForceMultiplexer(len(sources)))
    mux.set_name("applied_force_mux")
    for i, src in enumerate(sources):
        builder.Connect(src, mux.get_input_port(i))
    builder.Connect(mux.get_output_port(0), port)


def _make_station(scenario: Scenario, backend: str, meshcat, lcm):
    if backend == "sim":
        return make_sim_station(scenario, meshcat=meshcat)
    if backend == "lcm":
        if meshcat is not None:
            raise ValueError(
                "the lcm backend has no scene to draw: watch the robot with "
                "`alma robot-sim --meshcat` or play a log with `alma replay`"
            )

        return make_lcm_station(scenario, lcm)
    raise ValueError(f"backend {backend!r} is not available (known: sim, lcm)")


def _grasp_meter(builder, station, obj, period):
    """Ground truth of the wrench a grasped, world-welded object exerts on the gripper."""
    plant = station.plant
    instance = next(
        plant.GetModelInstanceByName(n)
        for n in _instance_names(plant)
        if n.startswith(f"{obj.name}::")
    )
    body = plant.get_body(plant.GetBodyIndices(instance)[0])
    joint = next(
        plant.get_joint(j)
        for j in plant.GetJointIndices(instance)
        if plant.get_joint(j).child_body().index() == body.index()
    )
    meter = builder.AddSystem(GraspWrenchMeter(plant, joint, body.default_mass()))
    builder.Connect(
        station.diagram.GetOutputPort(ports.SIM_REACTION_FORCES),
        meter.GetInputPort("reaction_forces"),
    )
    builder.Connect(
        station.diagram.GetOutputPort(ports.SIM_BODY_POSES), meter.GetInputPort("body_poses")
    )
    log = LogVectorOutput(meter.GetOutputPort("wrench"), builder, period)
    log.set_name(f"grasp_wrench_{obj.name}_log")
    return log


def _cop_meter(builder, station, period):
    """Ground truth: the centre of pressure of the feet's contacts (`CenterOfPressureMeter`)."""
    plant, model = station.plant, station.model
    feet = [
        plant.GetFrameByName(model.foot_frames[leg], station.robot).body() for leg in model.legs
    ]
    meter = builder.AddSystem(CenterOfPressureMeter(plant, feet))
    builder.Connect(
        station.diagram.GetOutputPort(ports.SIM_CONTACT_RESULTS),
        meter.GetInputPort("contact_results"),
    )
    log = LogVectorOutput(meter.GetOutputPort("cop"), builder, period)
    log.set_name("cop_log")
    return log


def _instance_names(plant):
    return [
        plant.GetModelInstanceName(ModelInstanceIndex(i))
        for i in range(plant.num_model_instances())
    ]


def _wire_wbc(builder, scenario, station, controller, period, robot, meshcat=None, gamepad=False):
    """Scripted references (if any) into the WBC; logs of references and WBC outputs."""
    references = pad = governor = None
    scales = controller_mass_scales(scenario)
    if gamepad and meshcat is None:
        raise ValueError("the gamepad is read from the Meshcat page: use it with --meshcat")
    if scenario.locomotion is not None:
        references = builder.AddSystem(LocomotionPlanner(scenario.locomotion, scales, robot))
        builder.Connect(
            station.diagram.GetOutputPort(ports.ESTIMATED_STATE),
            references.GetInputPort("estimated_state"),
        )
        if station.diagram.HasOutputPort(
            ports.MEASURED_JOINT_TORQUES
        ):  # foot forces: early touchdown
            builder.Connect(
                station.diagram.GetOutputPort(ports.MEASURED_JOINT_TORQUES),
                references.GetInputPort("measured_joint_torques"),
            )
        manip = _add_manipulation(builder, scenario, station, controller, period, references, robot)
        for name in OUTPUTS:
            if manip is None or name not in manip.owned:
                builder.Connect(references.GetOutputPort(name), controller.GetInputPort(name))
        governor = add_reach_governor(builder, scenario, station, references, manip, robot, period)
        if meshcat is not None:
            overlay = builder.AddSystem(LocomotionOverlay(meshcat, references, station.visualizer))
            builder.Connect(
                references.GetOutputPort("runtime"), overlay.GetInputPort("planner_runtime")
            )
        if gamepad:
            names = references.gait_names
            walk = scenario.locomotion.gait if scenario.locomotion.gait != "stand" else "trot"
            frame0 = frame_index(scenario.gripper.frame) if scenario.gripper is not None else 0
            pad = builder.AddSystem(
                GamepadCommand(
                    meshcat, (names.index("stand"), names.index(walk)), gripper_frame=frame0
                )
            )
            builder.Connect(
                pad.GetOutputPort("base_velocity_command"),
                (governor or references).GetInputPort("base_velocity_command"),
            )
            builder.Connect(
                pad.GetOutputPort("gait_command"), references.GetInputPort("gait_command")
            )
    elif not scenario.references.is_empty:
        references = builder.AddSystem(ScriptedReferences(scenario.references, scales))
        builder.Connect(
            station.diagram.GetOutputPort(ports.ESTIMATED_STATE),
            references.GetInputPort("estimated_state"),
        )
        manip = _add_manipulation(builder, scenario, station, controller, period, references, robot)
        for name in PORT_SIZES:
            if manip is None or name not in manip.owned:
                builder.Connect(references.GetOutputPort(name), controller.GetInputPort(name))
    else:
        manip = _add_manipulation(builder, scenario, station, controller, period, None, robot)
    if gamepad and manip is not None and manip.gripper is not None and manip.door is None:
        # arm mode of the gamepad (button B) drives the gripper reference's twist, X its frame

        if pad is None:
            pad = builder.AddSystem(
                GamepadCommand(meshcat, (0, 0), gripper_frame=frame_index(scenario.gripper.frame))
            )
        builder.Connect(
            pad.GetOutputPort("gripper_twist"), manip.gripper.GetInputPort("twist_command")
        )
        builder.Connect(
            pad.GetOutputPort("gripper_frame"), manip.gripper.GetInputPort("frame_command")
        )
    logs = {}
    for name in ("status", "task_errors", "contact_wrenches", "payload_estimate", "diagnostics"):
        logs[name] = LogVectorOutput(controller.GetOutputPort(name), builder, period)
        logs[name].set_name(f"{name}_log")
    if references is not None:
        for name in (
            "com_ref",
            "torso_ref",
            "swing_feet_ref",
            "gripper_ref",
            "gripper_wrench_ref",
            "gripper_mode",
            "contact_state",
        ):
            if references.HasOutputPort(name) and (manip is None or name not in manip.owned):
                logs[name] = LogVectorOutput(references.GetOutputPort(name), builder, period)
                logs[name].set_name(f"{name}_log")
    if manip is not None:
        manip.connect_references(references, logs)
        logs.update(manip.logs)
    return references, logs, manip


def _add_manipulation(builder, scenario, station, controller, period, references, robot):
    """The scenario's manipulation systems (`alma/manipulation/wiring.py`), or None without any."""
    blocks = ("gripper", "contact_estimation", "force_walking", "door_opening", "human")
    if all(getattr(scenario, b) is None for b in blocks):
        return None

    return add_manipulation(
        builder,
        scenario,
        station,
        controller,
        period,
        getattr(references, "gait_names", None),
        controller_mass_scales(scenario),
        robot,
    )
