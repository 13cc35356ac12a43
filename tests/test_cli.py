"""The command line: help, list, run with outputs, bench prints numbers."""

from __future__ import annotations

import json
import subprocess
import sys


def alma(*args, timeout=600):
    return subprocess.run(
        [sys.executable, "-m", "alma", *args], capture_output=True, text=True, timeout=timeout
    )


def test_help_lists_the_commands():
    proc = alma("--help")
    assert proc.returncode == 0
    for command in ("list", "run", "diagram", "bench"):
        assert command in proc.stdout
    run_help = alma("run", "--help").stdout
    for flag in ("--duration", "--meshcat", "--realtime", "--record", "--metrics", "--out"):
        assert flag in run_help


def test_list_shows_the_shipped_scenarios():
    proc = alma("list")
    names = [line.split()[0] for line in proc.stdout.splitlines() if line.strip()]
    assert proc.returncode == 0
    assert {"stand", "wbc_stand", "gripper_circle", "gripper_wrench"} <= set(names)


def test_run_short_writes_outputs(tmp_path):
    proc = alma("run", "stand", "--duration", "0.5", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert abs(metrics["sim_time_s"] - 0.5) < 1e-6 and metrics["fell"] is False
    assert (tmp_path / "replay.html").stat().st_size > 100_000
    assert (tmp_path / "stand.svg").is_file() and (tmp_path / "stand.dot").is_file()
    assert str(tmp_path / "replay.html") in proc.stdout


def test_bench_sim_prints_the_real_time_factor(tmp_path):
    out = tmp_path / "bench.json"
    proc = alma("bench", "sim", "--duration", "0.5", "--repeats", "1", "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "real-time factor" in proc.stdout
    result = json.loads(out.read_text())
    assert result["real_time_factor_median"] > 0
