"""Bad input wherever a user or a wire reaches the stack: a clear error or a counted rejection,
never a NaN torque, never a crashed diagram (property tests)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from alma.control.references import PORT_SIZES
from alma.control.wbc import STATUS_FALLBACK, STATUS_OK
from alma.planning.gamepad import GamepadLimits, gamepad_to_command
from alma.scenario import ScenarioError, load_scenario_text

BAD_NUMBERS = [".nan", ".inf", "-.inf", "1e400", "-1", "0", "abc", "[]", "{}", "''", "[1, 2]"]
# (YAML with one {v} slot, the field the error must name)
FIELDS = [
    ("duration: {v}", "duration"),
    ("ground_friction: {v}", "ground_friction"),
    ("controller: !Wbc {{rate_hz: {v}}}", "rate_hz"),
    ("controller: !Wbc {{sigma_min: {v}}}", "sigma_min"),
    ("controller: !Wbc {{payload: {{time_constant_s: {v}}}}}", "time_constant_s"),
    ("controller: !Wbc {{gains: {{com_xy: {{kp: [{v}]}}}}}}", "kp"),
    ("controller: !JointPd {{kp_leg: {v}}}", "kp_leg"),
    ("pushes: [{{t: 1.0, duration: {v}, force: [1, 0, 0]}}]", "duration"),
    ("pushes: [{{t: 1.0, force: [{v}, 0, 0]}}]", "force"),
    ("initial_pose: {{base_xy: [{v}, 0]}}", "base_xy"),
    ("sensing: {{velocity_noise: {v}}}", "velocity_noise"),
    ("sensing: {{latency_ticks: {v}}}", "latency_ticks"),
    ("scene_objects: [{{name: b, file: {v}}}]", "file"),
    ("controller: !Wbc {{}}\nlocomotion: {{gait: trot, commands: [{{t: 0, vx: {v}}}]}}", "vx"),
]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(FIELDS), st.sampled_from(BAD_NUMBERS))
def test_bad_scenario_values_give_one_line_errors_naming_the_field(spec, value):
    template, name = spec
    text = template.format(v=value)
    try:
        s = load_scenario_text(text, source="x.yaml")
    except ScenarioError as e:
        msg = str(e)
        assert "\n" not in msg and msg.startswith("x.yaml: ")
        assert name in msg or "scenario" in msg, msg
        return
    # what loads is usable: never a non-finite number
    assert value not in (".nan", ".inf", "-.inf", "1e400"), f"{text!r} loaded"
    assert np.isfinite(s.duration) and np.isfinite(s.controller.rate_hz)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.just(1e300)), max_size=6),
    st.floats(0.0, 0.9),
)
def test_gamepad_axes_of_any_value_give_bounded_finite_commands(axes, deadband):
    limits = GamepadLimits(deadband=deadband)
    cmd = gamepad_to_command(axes, limits)
    assert cmd.shape == (3,) and np.all(np.isfinite(cmd))
    assert abs(cmd[0]) <= limits.vx and abs(cmd[1]) <= limits.vy and abs(cmd[2]) <= limits.yaw_rate


@pytest.fixture(scope="module")
def wbc_system(robot):
    from alma.control.wbc_config import Wbc
    from alma.control.wbc_system import WholeBodyController

    system = WholeBodyController(Wbc())
    _, _, model = robot
    x = np.concatenate([model.q_nominal, np.zeros(model.nv)])
    return system, x


@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.sampled_from(sorted(PORT_SIZES)), st.sampled_from([np.nan, np.inf, -np.inf]), st.data())
def test_non_finite_references_on_any_port_fall_back_safely_and_recover(
    wbc_system, port, bad, data
):
    from pydrake.systems.analysis import Simulator

    system, x = wbc_system
    context = system.CreateDefaultContext()
    system.GetInputPort("estimated_state").FixValue(context, x)
    sim = Simulator(system, context)
    sim.Initialize()  # captures the hold references from the state
    good = system.hold_references(context).port_vectors()[port]
    v = np.array(good, float)
    v[data.draw(st.integers(0, v.size - 1))] = bad
    system.GetInputPort(port).FixValue(context, v)
    sim.AdvanceTo(context.get_time() + 0.01)
    tau, status = (
        system.GetOutputPort("actuation").Eval(context),
        system.GetOutputPort("status").Eval(context),
    )
    assert np.all(np.isfinite(tau)) and status[0] == STATUS_FALLBACK and status[3] >= 1
    from alma.control.wbc_status import DIAGNOSTICS, reason_text

    d = system.GetOutputPort("diagnostics").Eval(context)
    why = reason_text(d[DIAGNOSTICS["last_reason"]], d[DIAGNOSTICS["last_detail"]])
    assert why == f"non-finite input on port {port!r}"
    system.GetInputPort(port).FixValue(context, good)  # the input heals: so does the controller
    sim.AdvanceTo(context.get_time() + 0.01)
    tau, status = (
        system.GetOutputPort("actuation").Eval(context),
        system.GetOutputPort("status").Eval(context),
    )
    assert np.all(np.isfinite(tau)) and status[0] == STATUS_OK


def test_non_finite_and_out_of_range_base_commands_are_rejected_and_counted():
    from pydrake.systems.analysis import Simulator

    from alma.planning.config import Locomotion
    from alma.planning.system import COMMAND_LIMIT, LocomotionPlanner
    from alma.robot.model import load_robot_model

    _, _, model = load_robot_model()
    planner = LocomotionPlanner(Locomotion(gait="trot"))
    context = planner.CreateDefaultContext()
    planner.GetInputPort("estimated_state").FixValue(
        context, np.concatenate([model.q_nominal, np.zeros(model.nv)])
    )
    planner.GetInputPort("base_velocity_command").FixValue(context, [np.nan, 0.1, 0.0])
    planner.GetInputPort("gait_command").FixValue(context, [np.inf])
    sim = Simulator(planner, context)
    sim.AdvanceTo(0.2)
    assert planner.rejected_commands > 0
    for name in ("com_ref", "torso_ref", "swing_feet_ref", "contact_state"):
        assert np.all(np.isfinite(planner.GetOutputPort(name).Eval(context))), name
    # a huge command is clipped (not rejected), and -1 on the gait port means "no request"
    planner.GetInputPort("base_velocity_command").FixValue(context, [1e9, 0.0, 0.0])
    planner.GetInputPort("gait_command").FixValue(context, [-1.0])
    n = planner.rejected_commands
    sim.AdvanceTo(1.0)
    assert planner.rejected_commands == n
    com = planner.GetOutputPort("com_ref").Eval(context)
    assert np.all(np.isfinite(com)) and np.linalg.norm(com[3:5]) <= 1.2 * COMMAND_LIMIT


def test_an_unreadable_model_file_is_a_clear_error(tmp_path):
    from alma.cli import main

    junk = tmp_path / "junk.sdf"
    junk.write_text("<sdf version='1.9'><model name='x'><link name='l'><inertial><mass>-3</mass>")
    scenario = tmp_path / "s.yaml"
    scenario.write_text(f"duration: 0.01\nscene_objects: [{{name: j, file: {junk}}}]\n")
    assert main(["run", str(scenario)]) == 2
