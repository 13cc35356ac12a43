"""The manipulation systems in the diagram `alma.diagram.build` makes: who drives which port, the
contact-state merge, the applied-force multiplexer, and the sim-only grasps (engage on reach,
slip on overload)."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from alma.diagram import build
from alma.manipulation.wiring import ContactStateMerge
from alma.scenario import load_scenario, load_scenario_text
from alma.station.sim.door_model import DoorModel


def source(built, system, port: str) -> tuple[str, str]:
    """(system name, output port name) connected to `system`'s input `port`."""
    src, index = built.diagram.connection_map()[(system, system.GetInputPort(port).get_index())]
    return src.get_name(), src.get_output_port(index).get_name()


def named(built, name):
    return next(s for s in built.diagram.GetSystems() if s.get_name() == name)


def test_gripper_reference_owns_the_gripper_ports_and_the_contact_state():
    b = build(load_scenario("fixed_gripper_trot"))
    wbc = b.controller
    for port in ("gripper_ref", "gripper_wrench_ref", "gripper_mode"):
        assert source(b, wbc, port) == ("gripper_reference", port)
    assert source(b, wbc, "contact_state") == ("contact_state_merge", "contact_state")
    merge = named(b, "contact_state_merge")
    assert source(b, merge, "contact_state") == ("locomotion_planner", "contact_state")
    assert source(b, wbc, "com_ref") == ("locomotion_planner", "com_ref")
    assert b.manipulation.owned == {
        "gripper_ref",
        "gripper_wrench_ref",
        "gripper_mode",
        "contact_state",
    }
    assert not b.monitors  # nothing grasped


def test_door_behaviour_drives_the_gripper_reference_and_the_planner():
    b = build(load_scenario("door"))
    g, planner = named(b, "gripper_reference"), named(b, "locomotion_planner")
    for port in ("twist_command", "mode_command", "wrench_command"):
        assert source(b, g, port) == ("door_opening", port)
    for port in ("base_velocity_command", "gait_command"):
        assert source(b, planner, port) == ("door_opening", port)
    est = named(b, "contact_force_estimator")
    assert (
        est,
        est.GetInputPort("contact_state").get_index(),
    ) not in b.diagram.connection_map()  # all limbs
    assert source(b, est, "measured_joint_torques")[1] == "measured_joint_torques"
    assert len(b.monitors) == 1 and b.station.grasps[0].engage_distance > 0
    assert {
        "estimated_contact_forces",
        "true_foot_forces",
        "door_status",
        "object_poses_door",
    } <= set(b.logs)


PULL = """
controller: !Wbc {}
gripper: {frame: B}
contact_estimation: {use_contact_state: true}
locomotion: {gait: stand}
force_walking: {}
scene_objects:
  - {name: box, file: box.sdf, relative_to: gripper, xyz: [0.1, 0, 0], grasp: true, grip_force_limit: 100, mass_kg: 5.0}
human: {object: box, path: [{t: 1.0}, {t: 2.0, xy: [0.5, 0.0]}]}
pushes: [{t: 1.0, duration: 0.1, force: [0, 50, 0]}]
"""


def test_force_walking_human_and_pushes_share_the_applied_force_port():
    b = build(load_scenario_text(PULL))
    planner, walker = named(b, "locomotion_planner"), named(b, "force_triggered_walking")
    assert source(b, planner, "base_velocity_command") == (
        "force_triggered_walking",
        "base_velocity_command",
    )
    assert source(b, walker, "contact_forces") == ("contact_force_estimator", "contact_forces")
    est = named(b, "contact_force_estimator")
    assert source(b, est, "contact_state") == (
        "contact_state_merge",
        "contact_state",
    )  # use_contact_state
    station = b.station.diagram
    mux, _ = b.diagram.connection_map()[
        (station, station.GetInputPort("sim_applied_spatial_force").get_index())
    ]
    assert mux.get_name() == "applied_force_mux"
    assert {source(b, mux, mux.get_input_port(i).get_name())[0] for i in range(2)} == {
        "human",
        "push_generator",
    }
    assert b.station.plant.GetBodyByName("box").default_mass() == pytest.approx(5.0)
    assert b.station.grasps[0].force_limit == 100 and b.station.grasps[0].free_body


def test_contact_state_merge_sets_the_gripper_in_wrench_mode():
    merge = ContactStateMerge()
    ctx = merge.CreateDefaultContext()
    out = merge.GetOutputPort("contact_state")
    np.testing.assert_array_equal(out.Eval(ctx), [1, 1, 1, 1, 0])
    merge.GetInputPort("contact_state").FixValue(ctx, [1.0, 0, 0, 1, 0])
    merge.GetInputPort("gripper_mode").FixValue(ctx, [1.0])
    np.testing.assert_array_equal(out.Eval(ctx), [1, 0, 0, 1, 1])
    merge.GetInputPort("gripper_mode").FixValue(ctx, [0.0])
    np.testing.assert_array_equal(out.Eval(ctx), [1, 0, 0, 1, 0])


def door_at_the_gripper(offset_x: float, engage: float = 0.01) -> str:
    """A stand scenario with a door whose handle is `offset_x` beyond the initial gripper pose."""
    from alma.station.sim.station import initial_robot_configuration

    _, X_WG0, _ = initial_robot_configuration(load_scenario("stand"))
    d = DoorModel()
    p_handle = np.array(
        [
            -(d.thickness / 2 + d.handle_standoff),
            d.width / 2 - (d.width - d.handle_inset),
            d.handle_height,
        ]
    )
    xyz = X_WG0.translation() - p_handle + [offset_x, 0.0, 0.0]
    return f"""
controller: !JointPd {{}}
scene_objects:
  - {{name: door, file: door.sdf, xyz: [{xyz[0]}, {xyz[1]}, {xyz[2]}], attach: world, grasp: true,
     grasp_frame: handle, grasp_engage_distance: {engage}, door: {{}}}}
"""


def simulate(text: str, t: float, arm_speed: list | None = None):
    b = build(load_scenario_text(text))
    sim = Simulator(b.diagram)
    for m in b.monitors:
        m.attach(sim)
    sim.Initialize()
    plant, spec = b.station.plant, b.station.grasps[0]
    active_at_start = plant.GetConstraintActiveStatus(
        plant.GetMyContextFromRoot(sim.get_context()), spec.constraint
    )
    sim.AdvanceTo(t)
    if arm_speed is not None:  # the arm's largest joint speed over the run
        arm_speed.append(
            float(np.abs(b.state_log.FindLog(sim.get_context()).data()[25 + 18 :]).max())
        )
    active = plant.GetConstraintActiveStatus(
        plant.GetMyContextFromRoot(sim.get_context()), spec.constraint
    )
    return active_at_start, active, b.monitors[0].events[spec.name]


def test_grasp_captures_the_handle_then_welds_without_a_snap():
    """6 mm off the handle, inside the 1 cm capture region: the closing gripper pulls G onto the
    handle (the bushing ramps in), then the weld takes over; the wrist never jerks."""
    speed = []
    start, active, events = simulate(door_at_the_gripper(0.006), 0.8, speed)
    assert not start and active
    assert [e[1] for e in events.log] == ["capturing", "engaged"]
    assert events.log[0][0] == 0.0 and 0.2 <= events.engaged_at <= 0.6
    # rad/s: 2.9 measured (2.5 on a rigid handle, 4.0 with the lever's damping at 0.05 N·m·s/rad);
    # the weld switched on 6 mm off gives 4.6 (and tens at a few degrees off)
    assert speed[0] < 3.5


def test_grasp_stays_open_away_from_the_handle():
    start, active, events = simulate(door_at_the_gripper(0.03), 0.02)
    assert not start and not active and events.engaged_at is None


BOX = """
controller: !JointPd {{}}
scene_objects:
  - {{name: box, file: box.sdf, relative_to: gripper, xyz: [0.1, 0, 0], grasp: true, grip_force_limit: {limit}}}
"""


@pytest.mark.parametrize("limit, slips", [(15.0, True), (150.0, False)])
def test_grip_slips_when_it_must_carry_more_than_its_limit(limit, slips):
    """The 3.3 kg box weighs 32 N."""
    start, active, events = simulate(BOX.format(limit=limit), 0.3)
    assert events.engaged_at == 0.0  # grasped from the start
    assert active is not slips and (events.released_at is not None) is slips
    if not slips:
        assert 25.0 < events.max_force < 60.0
