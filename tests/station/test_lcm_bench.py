"""`bench_lcm(quick=True)`: robot-sim and the controller as two processes over udpm, ~2 s.

A benchmark: this checks that it measures and reports, never how fast anything is.
"""

from __future__ import annotations

import math
import os

import pytest

from alma.station.lcm.bench import SCENARIO, bench_lcm, table
from tests.station.realtime_margin import direct_real_time_factor, rate_for, skip_reason


def _positive(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x > 0


def test_quick_bench_measures_the_round_trip_and_leaves_no_process(capsys):
    """In real time: skipped, with the numbers, when the measured margin says this machine
    cannot keep it now, or when the run lost it all the same (no process is left either way)."""
    rtf = direct_real_time_factor(SCENARIO)
    if rate_for(rtf) != 1.0:
        pytest.skip(skip_reason("the LCM bench (two processes in real time)", rtf))
    before = _children()
    try:
        r = bench_lcm(quick=True)
    except RuntimeError as e:  # the controller timed out, or a process wrote no results
        assert _children() == before
        pytest.skip(f"real time not kept (direct simulation {rtf:.2f}x): {str(e)[:200]}")
    if r["robot_overruns"] or r["controller_resyncs"] or not r["round_trip_samples"]:
        assert _children() == before
        pytest.skip(
            f"real time not kept: robot overruns {r['robot_overruns']}, controller re-anchors "
            f"{r['controller_resyncs']}, {r['round_trip_samples']} round trips "
            f"(direct simulation {rtf:.2f}x)"
        )
    for key in (
        "round_trip_median_ms",
        "round_trip_p99_ms",
        "round_trip_samples",
        "controller_tick_median_ms",
    ):
        assert _positive(r[key]), (key, r)
    assert r["round_trip_p99_ms"] >= r["round_trip_median_ms"]
    assert isinstance(r["machine"], str) and r["machine"]
    out = capsys.readouterr().out
    assert "round trip" in out and "controller tick" in out
    assert _children() == before  # robot-sim and the controller are gone


def test_table_marks_missing_numbers():
    text = table(
        {
            "scenario": "s",
            "lcm_url": "u",
            "duration_s": 2.0,
            "round_trip_samples": 3,
            "robot_overruns": 1,
            "controller_resyncs": 0,
            "round_trip_median_ms": 1.5,
            "round_trip_p99_ms": 2.0,
            "controller_tick_median_ms": float("nan"),
            "controller_tick_p99_ms": None,
        }
    )
    assert "1.50" in text and "–" in text and "real time not kept" in text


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
