"""The LCM station: the robot over LCM, exporting the same controller-facing ports as the sim.

    state channel ─► LcmSubscriberSystem ─► StateReceiver ─► estimated_state, measured_joint_torques,
                                                             measured_imu, measured_joint_*
    actuation ─► CommandSender ─► LcmPublisherSystem ─► command channel
                 StatusSender ─► LcmPublisherSystem ─► status channel

`make_lcm_station(scenario)` builds it from the scenario's `lcm:` block (channels, rates,
safety limits) and the controller's rate. Besides the contract of `ports.py` it exports
LCM-only ports, named `lcm_*` as the sim's extras are `sim_*`: the robot's foot contact flags
and the receiver's safety vector (outputs), and the WBC's status and task errors (inputs, fed
into the status channel when connected). The controller never needs them.

There is no `LcmInterfaceSystem` here: `lcm_loop.ControllerLoop` is this side's LCM pump. It
waits on the state channel, has each message judged as it arrives, moves the context clock
with the messages and publishes right after each control tick (the publishers fire on
forced publish only). `alma robot-sim`'s diagram, which a plain real-time loop drives, has one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from pydrake.lcm import DrakeLcm, DrakeLcmParams
from pydrake.systems.framework import DiagramBuilder, TriggerType
from pydrake.systems.lcm import LcmPublisherSystem, LcmSubscriberSystem, PySerializer

from alma.control.wbc_config import TASK_NAMES
from alma.estimation.estimation_config import uses_filter
from alma.robot.model import RobotModel, load_robot_model
from alma.station import ports
from alma.station.lcm.codec import damping_gains
from alma.station.lcm.config import Channels, LcmConfig
from alma.station.lcm.lcmtypes import controller_status_t, joint_command_t, robot_state_t
from alma.station.lcm.receiver import StateReceiver
from alma.station.lcm.sender import CommandSender, StatusSender
from alma.station.lcm.serializer import TaggedSerializer

if TYPE_CHECKING:  # the type alone: the station never imports the schema (issue 13)
    from alma.scenario import Scenario

# LCM-only ports (never read by a controller).
LCM_FOOT_CONTACTS = "lcm_foot_contacts"  # output: the robot's foot contact flags (model.legs order)
LCM_SAFETY = "lcm_safety"  # output: the receiver's safety vector (lcm_receiver.SAFETY_*)
LCM_CONTROLLER_STATUS = "lcm_controller_status"  # input: the WBC's `status` (5), optional
LCM_TASK_ERRORS = "lcm_task_errors"  # input: the WBC's `task_errors`, optional
LCM_ONLY_INPUTS = (LCM_CONTROLLER_STATUS, LCM_TASK_ERRORS)
LCM_ONLY_OUTPUTS = (LCM_FOOT_CONTACTS, LCM_SAFETY)


@dataclass
class LcmStation:
    diagram: object  # the station Diagram, exporting the `ports` contract
    model: RobotModel
    lcm: object  # the DrakeLcm it talks on
    config: LcmConfig
    channels: Channels
    period: float  # the control period (s): one state → one tick → one command
    subscriber: object  # LcmSubscriberSystem of the state channel
    receiver: StateReceiver
    command_publisher: object
    status_publisher: object
    plant: object = None  # there is no plant on this side
    visualizer: object = None
    is_lcm: bool = True


def make_lcm_station(scenario: Scenario, lcm=None) -> LcmStation:
    """The LCM station for `scenario`; `lcm` defaults to a DrakeLcm on `scenario.lcm.url`."""
    config = scenario.lcm
    if lcm is None:
        lcm = DrakeLcm(config.url)
    channels = Channels.from_config(config)
    period = 1.0 / scenario.controller.rate_hz
    _, _, model = load_robot_model()

    builder = DiagramBuilder()
    subscriber = builder.AddNamedSystem(
        "state_subscriber",
        LcmSubscriberSystem(channels.state, TaggedSerializer(robot_state_t), lcm),
    )
    receiver = builder.AddSystem(  # (with the filter on this side, the raw sensors suffice)
        StateReceiver(
            model, period, config.max_state_age_s, channels.state, not uses_filter(scenario)
        )
    )
    builder.Connect(subscriber.get_output_port(), receiver.GetInputPort("lcm_message"))

    kd = damping_gains(model, config.damping_kd_leg, config.damping_kd_arm)
    sender = builder.AddSystem(CommandSender(model, period, kd))
    builder.Connect(receiver.GetOutputPort("safety"), sender.GetInputPort("safety"))
    forced = {TriggerType.kForced}
    command_publisher = builder.AddNamedSystem(
        "command_publisher",
        LcmPublisherSystem(
            channels.command, PySerializer(joint_command_t), lcm, publish_triggers=forced
        ),
    )
    builder.Connect(sender.GetOutputPort("command"), command_publisher.get_input_port())

    status = builder.AddSystem(StatusSender(period, TASK_NAMES))
    builder.Connect(receiver.GetOutputPort("safety"), status.GetInputPort("safety"))
    status_publisher = builder.AddNamedSystem(
        "status_publisher",
        LcmPublisherSystem(
            channels.status, PySerializer(controller_status_t), lcm, publish_triggers=forced
        ),
    )
    builder.Connect(status.GetOutputPort("status"), status_publisher.get_input_port())

    builder.ExportInput(sender.GetInputPort("actuation"), ports.ACTUATION)
    builder.ExportInput(sender.GetInputPort("gripper_command"), ports.GRIPPER_COMMAND)
    builder.ExportOutput(receiver.GetOutputPort("estimated_state"), ports.ESTIMATED_STATE)
    for name in (ports.MEASURED_JOINT_TORQUES,) + ports.SENSOR_OUTPUTS:
        builder.ExportOutput(receiver.GetOutputPort(name), name)
    builder.ExportOutput(receiver.GetOutputPort("foot_contacts"), LCM_FOOT_CONTACTS)
    builder.ExportOutput(receiver.GetOutputPort("safety"), LCM_SAFETY)
    builder.ExportInput(status.GetInputPort("controller_status"), LCM_CONTROLLER_STATUS)
    builder.ExportInput(status.GetInputPort("task_errors"), LCM_TASK_ERRORS)
    diagram = builder.Build()
    diagram.set_name("station")
    return LcmStation(
        diagram,
        model,
        lcm,
        config,
        channels,
        period,
        subscriber,
        receiver,
        command_publisher,
        status_publisher,
    )


def offline_lcm(url: str):
    """A DrakeLcm on `url` that never touches the network (for building and drawing diagrams)."""
    return DrakeLcm(DrakeLcmParams(lcm_url=url, defer_initialization=True))


def connect_controller_status(builder, station: LcmStation, controller) -> None:
    """Feeds the controller's `status` and `task_errors` (if it has them) to the status channel."""
    for output, station_input in (
        ("status", LCM_CONTROLLER_STATUS),
        ("task_errors", LCM_TASK_ERRORS),
    ):
        if controller.HasOutputPort(output):
            port = controller.GetOutputPort(output)
            if port.size() == station.diagram.GetInputPort(station_input).size():
                builder.Connect(port, station.diagram.GetInputPort(station_input))
