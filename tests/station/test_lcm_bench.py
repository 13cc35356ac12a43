"""`bench_lcm(quick=True)`: robot-sim and the controller as two processes over udpm, ~2 s.

A benchmark: this checks that it measures and reports, never how fast anything is.
"""

from __future__ import annotations

import math
import os

import pytest

from alma.station.lcm_bench import bench_lcm, table, wire_round_trips


def _positive(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x > 0


def test_quick_bench_measures_the_round_trip_and_leaves_no_process(capsys):
    before = _children()
    r = bench_lcm(quick=True)
    for key in ("round_trip_median_ms", "round_trip_p99_ms", "round_trip_samples", "controller_tick_median_ms"):
        assert _positive(r[key]), (key, r)
    assert r["round_trip_p99_ms"] >= r["round_trip_median_ms"]
    assert isinstance(r["machine"], str) and r["machine"]
    if r["wire_round_trip_samples"] is not None:  # (the lcm wheel's lcm-logger was there)
        assert _positive(r["wire_round_trip_median_ms"]) and _positive(r["wire_round_trip_p99_ms"]), r
    out = capsys.readouterr().out
    assert "round trip" in out and "controller tick" in out
    assert _children() == before  # robot-sim, the controller and lcm-logger are all gone


def test_table_and_log_parsing_without_processes(tmp_path):
    import lcm

    from alma.station.lcmtypes import joint_command_t, robot_state_t

    log_file = tmp_path / "x.lcmlog"
    log = lcm.EventLog(str(log_file), "w", overwrite=True)
    for k in range(3):
        state = robot_state_t()
        state.utime = 2500 * (k + 1)
        log.write_event(10_000 * k, "P_STATE", state.encode())
        command = joint_command_t()
        command.state_utime = state.utime
        log.write_event(10_000 * k + 1_500, "P_COMMAND", command.encode())
    command = joint_command_t()
    command.state_utime = 0  # (names no logged state: the controller's goodbye damping)
    log.write_event(40_000, "P_COMMAND", command.encode())
    log.close()
    assert wire_round_trips(log_file, "P_") == pytest.approx([1.5, 1.5, 1.5])
    text = table({"scenario": "s", "lcm_url": "u", "duration_s": 2.0, "round_trip_samples": 3,
                  "robot_overruns": 0, "controller_resyncs": 0, "round_trip_median_ms": 1.5,
                  "round_trip_p99_ms": 2.0, "wire_round_trip_median_ms": None, "wire_round_trip_p99_ms": None,
                  "controller_tick_median_ms": 1.0, "controller_tick_p99_ms": 1.2})
    assert "1.50" in text and "–" in text


def _children() -> set[int]:
    """Live child processes of this test process (Linux: /proc/<pid>/task/*/children)."""
    pids: set[int] = set()
    for task in os.listdir(f"/proc/{os.getpid()}/task"):
        try:
            with open(f"/proc/{os.getpid()}/task/{task}/children") as f:
                pids |= {int(p) for p in f.read().split()}
        except OSError:
            pass
    return pids
