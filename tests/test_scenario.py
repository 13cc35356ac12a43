"""Typed scenarios: shipped ones load; malformed ones give one line naming file and field, exit 2."""

from __future__ import annotations

import subprocess
import sys

import pytest

from alma.scenario import (
    JointPd,
    ScenarioError,
    load_scenario,
    load_scenario_text,
    shipped_scenarios,
)


def test_shipped_scenarios_load():
    names = shipped_scenarios()
    assert "stand" in names
    for name in names:
        s = load_scenario(name)
        assert s.name == name and s.duration > 0
    stand = load_scenario("stand")
    assert isinstance(stand.controller, JointPd) and stand.controller.rate_hz == 400
    assert stand.plant.time_step == 0.001 and stand.plant.discrete_contact_approximation == "sap"


@pytest.mark.parametrize(
    "text, field, words",
    [
        ("durration: 3", "durration", "unknown field"),
        ("initial_pose: {drop_hight: 0.1}", "initial_pose.drop_hight", "unknown field"),
        ("duration: [1, 2]", "duration", "float"),
        ("initial_pose: {base_xy: [1, 'a']}", "initial_pose.base_xy", "float"),
        ("controller: !Nope {}", "controller", "Nope"),
        ("controller: !JointPd {kp_leg: [1]}", "controller.kp_leg", "kp_leg"),
        ("duration: -1", "duration", "> 0"),
        (
            "scene_objects: [{name: b, file: no_such.sdf}]",
            "scene_objects[0].file",
            "no such model file",
        ),
        ("plant: {time_step: 0}", "plant.time_step", "> 0"),
    ],
)
def test_bad_fields_name_file_and_field(text, field, words):
    with pytest.raises(ScenarioError) as e:
        load_scenario_text(text, source="bad.yaml")
    message = str(e.value)
    assert "\n" not in message
    assert message.startswith(f"bad.yaml: {field}:"), message
    assert words in message


def test_bad_path():
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario("/nonexistent/x.yaml")
    with pytest.raises(ScenarioError, match="not a shipped scenario"):
        load_scenario("no_such_scenario_name")


def test_cli_malformed_scenario_one_line_exit_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\ncontroller: !JointPd {kp_leg: fast}\n")
    proc = subprocess.run(
        [sys.executable, "-m", "alma", "run", str(bad)], capture_output=True, text=True
    )
    assert proc.returncode == 2
    lines = [l for l in proc.stderr.splitlines() if l.strip()]
    assert len(lines) == 1, proc.stderr
    assert str(bad) in lines[0] and "controller" in lines[0]


def test_user_scenario_with_a_scene_object(tmp_path):
    path = tmp_path / "with_box.yaml"
    path.write_text(
        "duration: 0.2\nscene_objects:\n  - {name: payload, file: box.sdf, xyz: [1.0, 0.0, 0.1]}\n"
    )
    from alma.diagram import build

    s = load_scenario(str(path))
    assert s.name == "with_box"
    built = build(s)
    plant = built.station.plant
    box = plant.GetBodyByName("box", plant.GetModelInstanceByName("payload::box"))
    assert box.default_mass() == pytest.approx(3.3)
