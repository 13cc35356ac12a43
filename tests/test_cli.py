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


def test_describe_prints_the_hierarchy_levels_tasks_and_gains(capsys):
    from alma.cli import main

    assert main(["describe", "door"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    level = {name: i for i, line in enumerate(lines) if (name := line.strip()).startswith("level ")}
    assert list(level) == ["level 1  (hard constraints)", "level 2", "level 3"]
    assert (
        lines.index("    eom")
        < level["level 2"]
        < [i for i, line in enumerate(lines) if "com_xy" in line][0]
    )
    assert (
        "com_xy                 w=20  kp=80  kd=18" in out
    )  # Table I's gains, from the YAML defaults
    assert (
        "door_opening: " in out and "walk_start_angle_deg=3.0" in out
    )  # what the scenario changed
    assert main(["describe", "no_such_scenario"]) == 2
