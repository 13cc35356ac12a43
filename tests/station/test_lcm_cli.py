"""The LCM command line: `alma diagram` of both backends, one-line errors, the log reader."""

from __future__ import annotations

from pathlib import Path

import lcm
import numpy as np
import pytest

from alma.cli import main
from alma.diagram import build
from alma.scenario import load_scenario
from alma.station.lcm.codec import state_message
from alma.station.lcm.replay import read_states
from alma.station.lcm.station import offline_lcm
from alma.viz.diagram_export import diagram_dot

DIAGRAMS = Path(__file__).resolve().parents[2] / "diagrams"


def test_committed_lcm_diagram_is_current_and_shares_the_controller():
    scenario = load_scenario("gripper_circle")
    committed = DIAGRAMS / "gripper_circle_lcm.dot"
    assert committed.is_file() and (DIAGRAMS / "gripper_circle_lcm.svg").is_file(), (
        "run `make diagrams`"
    )
    built = build(scenario, backend="lcm", lcm=offline_lcm(scenario.lcm.url))
    current = diagram_dot(built.diagram)
    assert current == committed.read_text(), f"{committed} is stale; run `make diagrams`"
    sim = (DIAGRAMS / "gripper_circle.dot").read_text()
    for system in ("whole_body_controller", "scripted_references", "state_log", "state_estimator"):
        assert system in sim and system in current  # the same controller diagram on both stations
    # (the stations' own systems, one level down: the estimator wraps each station)
    lcm_station, sim_station = (
        diagram_dot(b.station.diagram) for b in (built, build(load_scenario("gripper_circle")))
    )
    for system in ("state_receiver", "command_sender", "LcmSubscriberSystem", "LcmPublisherSystem"):
        assert system in lcm_station and system not in sim_station


def test_alma_diagram_backend_lcm_writes_the_lcm_name(tmp_path, capsys):
    assert main(["diagram", "gripper_circle", "--backend", "lcm", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "gripper_circle_lcm.dot").read_text() == (
        DIAGRAMS / "gripper_circle_lcm.dot"
    ).read_text()


def test_run_on_lcm_rejects_scene_flags_and_times_out_in_one_line(tmp_path, capsys):
    assert main(["run", "gripper_circle", "--backend", "lcm", "--meshcat"]) == 2
    assert "sim backend" in capsys.readouterr().err
    lonely = tmp_path / "lonely.yaml"  # memq:// in a process of its own: no robot will ever answer
    lonely.write_text(
        "controller: !JointPd {}\nbackend: lcm\nlcm: {url: 'memq://', first_state_timeout_s: 0.2}\n"
    )
    assert main(["run", str(lonely), "--duration", "0.1"]) == 1
    err = capsys.readouterr().err.strip()
    assert (
        len(err.splitlines()) == 1
        and "no valid robot state on 'ALMA_STATE'" in err
        and "robot-sim" in err
    )


def test_scenario_checks_the_lcm_block(tmp_path):
    from alma.scenario import ScenarioError, load_scenario_text

    with pytest.raises(ScenarioError, match="lcm.max_state_age_s: must be > 0"):
        load_scenario_text("lcm: {max_state_age_s: 0}")
    with pytest.raises(ScenarioError, match="backend: must be sim or lcm"):
        load_scenario_text("backend: ros")
    assert load_scenario_text("backend: lcm").lcm.url.endswith("?ttl=0")


def test_read_states_keeps_valid_states_and_counts_the_rest(tmp_path, robot):
    model = robot[2]
    path = tmp_path / "run.lcmlog"
    log = lcm.EventLog(str(path), "w", overwrite=True)
    x = np.concatenate([model.q_nominal, np.zeros(model.nv)])
    for k in range(5):
        msg = state_message(model, 1_000_000 + 2500 * k, k, x, np.zeros(18), np.ones(4), 1)
        log.write_event(k, "X_STATE", msg.encode())
    bad = state_message(model, 0, 9, x * np.nan, np.zeros(18), np.ones(4), 1)
    log.write_event(9, "X_STATE", bad.encode())
    log.write_event(10, "X_COMMAND", b"not a state")
    log.close()
    states = read_states(path, model)
    assert (
        states.channel == "X_STATE"
        and len(states.times) == 5
        and states.skipped == {"non_finite": 1}
    )
    np.testing.assert_allclose(states.times, [0, 0.0025, 0.005, 0.0075, 0.01])
    assert states.channels == {"X_STATE": 6, "X_COMMAND": 1}
    with pytest.raises(ValueError, match="no valid robot_state_t"):
        read_states(path, model, channel="X_COMMAND")
