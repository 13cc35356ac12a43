"""`alma run SCENARIO --meshcat --gamepad`: the gamepad drives the planner and, in arm mode, the
gripper reference."""

from __future__ import annotations

import pytest
from pydrake.geometry import Meshcat

from alma.diagram import build
from alma.scenario import load_scenario


@pytest.fixture(scope="module")
def meshcat():
    return Meshcat()


def _sources(diagram, system, port_name):
    """(system name, port name) feeding `system`'s input port (None when unconnected)."""
    port = system.GetInputPort(port_name)
    for dst, src in diagram.connection_map().items():
        if dst[0] is system and dst[1] == port.get_index():
            return src[0].get_name(), src[0].get_output_port(src[1]).get_name()
    return None


def test_gamepad_drives_the_base_and_the_gripper_reference(meshcat):
    built = build(load_scenario("fixed_gripper_trot"), meshcat=meshcat, gamepad=True)
    planner = built.references
    gripper = built.manipulation.gripper
    # (through the reach governor: the scenario's `locomotion.reach_limit`)
    governor = next(s for s in built.diagram.GetSystems() if s.get_name() == "reach_governor")
    assert _sources(built.diagram, planner, "base_velocity_command") == (
        "reach_governor",
        "base_velocity_command",
    )
    assert _sources(built.diagram, governor, "base_velocity_command") == (
        "gamepad_command",
        "base_velocity_command",
    )
    assert _sources(built.diagram, gripper, "twist_command") == ("gamepad_command", "gripper_twist")
    assert _sources(built.diagram, gripper, "frame_command") == ("gamepad_command", "gripper_frame")


def test_the_gamepad_needs_meshcat():
    with pytest.raises(ValueError, match="meshcat"):
        build(load_scenario("fixed_gripper_trot"), gamepad=True)
