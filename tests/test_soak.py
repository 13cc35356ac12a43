"""The soak's short form: a random walk of commands and gait switches with the gripper held,
judged and cleared chunk by chunk (`make soak` runs the 10-minute form and its timing and
memory acceptance; timings are never asserted here)."""

from __future__ import annotations

from alma.diagram import build
from experiments.soak import _logs, random_walk, soak, soak_scenario


def test_the_random_walk_switches_gaits_within_each_gaits_commands():
    commands = random_walk(120.0, seed=3)
    assert commands[0].gait == "stand" and commands[-1].t >= 115.0
    assert {c.gait for c in commands} == {"stand", "trot", "pace", "static_walk"}
    assert all(2.0 <= b.t - a.t <= 5.0 for a, b in zip(commands[1:], commands[2:]))
    assert all(c.vy == 0.0 for c in commands if c.gait in ("pace", "static_walk", "stand"))
    assert random_walk(120.0, seed=3) == commands != random_walk(120.0, seed=4)


def test_a_short_soak_neither_falls_nor_falls_back_and_keeps_no_logs():
    result = soak(10.0, 5.0, seed=0)
    assert [c["t_end_s"] for c in result["chunks"]] == [5.0, 10.0]
    assert result["falls"] == 0 and result["fallback_ticks"] == 0 and result["qp_failures"] == 0
    assert result["clamp_ticks"] == 0 and result["gait_switches"] >= 2


def test_the_soak_clears_every_log_of_the_diagram_the_estimators_too():
    built = build(soak_scenario(5.0, seed=0))
    cleared = {id(log) for log in _logs(built)}
    expected = [built.state_log, built.torque_log, built.true_state_log, built.demand_log]
    expected += [*built.logs.values(), *built.estimator_logs.values()]
    assert built.estimator_logs, "the soak runs the default estimator"
    assert all(id(log) in cleared for log in expected if log is not None)
