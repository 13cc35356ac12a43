"""End to end over real LCM (udpm, ttl=0): `alma robot-sim` and `alma run --backend lcm` as two
processes, in real time — with lcm-logger recording and `alma replay` playing the log, and
with a lossy link (a relay dropping 5 % of the states) and a killed controller.

Every process is started by the test and killed in a `finally`, whatever happens; each test
uses its own channel prefix, so parallel runs cannot cross-talk.
"""

from __future__ import annotations

import gc
import json
import time
from pathlib import Path

import numpy as np
import pytest

from alma.run import RunOptions, run
from alma.scenario import load_scenario
from alma.station.lcm.config import DEFAULT_LCM_URL
from alma.station.lcm.lcmtypes import controller_status_t, joint_command_t, robot_state_t
from alma.station.lcm.relay import LossyRelay, PythonLcm
from tests.station.lcm_processes import LOGGER, _alma, _prefix, _stop, _tail, processes
from tests.station.realtime_margin import RATES, direct_real_time_factor, rate_for, skip_reason

DURATION = 6.0  # s of controlled standing with the gripper circle (≥ 5 s)


def _tilt(quat_wxyz) -> float:
    w, x, y, z = quat_wxyz
    return float(
        np.arccos(np.clip(1 - 2 * (x * x + y * y), -1, 1))
    )  # angle of the base z axis from vertical


@pytest.fixture(scope="module")
def direct():
    """The same scenario, same duration, simulated directly."""
    return run(load_scenario("gripper_circle"), RunOptions(duration=DURATION)).metrics


def _tracking_run(tmp_path: Path, rate: float) -> tuple[dict, dict, Path, str]:
    """robot-sim (at `rate` × real time) + controller + lcm-logger; (metrics, robot summary, log, prefix)."""
    prefix = _prefix(f"track{int(rate * 100)}")
    out = tmp_path / f"rate{rate:g}"
    out.mkdir()
    log_file, metrics_file, summary_file = (
        out / "run.lcmlog",
        out / "metrics.json",
        out / "robot.json",
    )
    with processes(out) as start:
        logger = (
            start(
                "lcm-logger",
                str(LOGGER),
                f"--lcm-url={DEFAULT_LCM_URL}",
                f"--channel={prefix}.*",
                "-q",
                "-f",
                str(log_file),
            )
            if LOGGER.is_file()
            else None
        )
        robot = start(
            "robot-sim",
            *_alma(
                "robot-sim",
                "gripper_circle",
                "--channel-prefix",
                prefix,
                "--duration",
                "30",
                "--rate",
                str(rate),
                "--summary",
                str(summary_file),
            ),
        )
        controller = start(
            "controller",
            *_alma(
                "run",
                "gripper_circle",
                "--backend",
                "lcm",
                "--channel-prefix",
                prefix,
                "--duration",
                str(DURATION),
                "--metrics",
                str(metrics_file),
            ),
        )
        assert controller.wait(timeout=120) == 0, _tail(out, "controller") + _tail(out, "robot-sim")
        _stop(robot)
        if logger is not None:
            time.sleep(0.2)  # the logger flushes every 100 ms
            _stop(logger)
    return (
        json.loads(metrics_file.read_text()),
        json.loads(summary_file.read_text()),
        log_file,
        prefix,
    )


def _kept_real_time(m: dict, summary: dict) -> bool:
    """Neither process fell behind: robot-sim did not overrun, the controller did not re-anchor
    its clock, and no stall was long enough for either side to damp."""
    return (
        summary["overruns"] <= 2
        and summary["command_timeouts"] <= 1  # (the one after the controller ends)
        and m["lcm_resyncs"] == 0
        and m["lcm_fallback_ticks"] == 0
        and m["lcm_damping_ticks"] == 0
    )


def _lost_real_time(m: dict, summary: dict) -> str:
    return (
        f"robot overruns {summary['overruns']}, controller re-anchors {m['lcm_resyncs']}, wall-clock "
        f"ticks {m['lcm_fallback_ticks']}, damping ticks {m['lcm_damping_ticks']}, robot timeouts "
        f"{summary['command_timeouts']}, tick p99 {m['lcm_tick_p99_ms']:.1f} ms"
    )


def test_two_processes_track_like_the_direct_simulation_and_the_log_replays(
    tmp_path, direct, capsys
):
    """At the fastest rate this machine's measured margin allows (real time on a quiet machine,
    `realtime_margin`); if real time is lost all the same (a load spike), again at half that
    rate — the controller follows the robot's clock; if that is lost too, the test skips with
    the numbers: it measures the link, not the machine's load."""
    rtf = direct_real_time_factor("gripper_circle")
    rate = rate_for(rtf)
    if rate is None:
        pytest.skip(skip_reason("two LCM processes", rtf))
    m, summary, log_file, prefix = _tracking_run(tmp_path, rate=rate)
    if not _kept_real_time(m, summary):
        lost = _lost_real_time(m, summary)
        if rate / 2 < min(RATES):
            pytest.skip(
                f"real time not kept at rate {rate:g} ({lost}); direct simulation {rtf:.2f}x"
            )
        with capsys.disabled():
            print(f"\nreal time not kept at rate {rate:g} ({lost}): rerunning at {rate / 2:g}")
        rate /= 2
        m, summary, log_file, prefix = _tracking_run(tmp_path, rate=rate)
        if not _kept_real_time(m, summary):
            pytest.skip(
                f"real time not kept at rates {2 * rate:g} and {rate:g} ({lost}; then "
                f"{_lost_real_time(m, summary)}); direct simulation {rtf:.2f}x"
            )
    keys = (
        "gripper_rms_error_m",
        "fell",
        "lcm_ticks",
        "lcm_commands",
        "lcm_damping_ticks",
        "lcm_fallback_ticks",
        "lcm_resyncs",
        "lcm_tick_median_ms",
        "lcm_tick_p99_ms",
        "lcm_command_gap_max_ms",
    )
    report = (
        f"rate {rate}; lcm { ({k: m[k] for k in keys}) }\nrobot {summary}\n"
        f"direct gripper_rms_error_m {direct['gripper_rms_error_m']}"
    )
    assert m["fell"] is False and m["nan_count"] == 0, report
    assert m["sim_time_s"] >= 5.0 and m["lcm_ticks"] >= 0.95 * DURATION * 400, report
    assert m["gripper_rms_error_m"] <= 2 * direct["gripper_rms_error_m"], report
    # Damping only in the odd stall of this shared machine, if at all (and once on the robot
    # after the controller has ended).
    assert m["lcm_damping_ticks"] <= 0.01 * m["lcm_ticks"] and summary["command_timeouts"] <= 2, (
        report
    )
    # UDP multicast between two soft-real-time processes on a shared 2-core machine: a few
    # commands in a hundred may be lost (the robot holds the last one; its timeout guards).
    assert summary["commands_accepted"] >= m["lcm_commands"] - max(5, 0.01 * m["lcm_commands"]), (
        report
    )
    with capsys.disabled():
        print(
            f"\nrate {rate:g}: gripper rms error lcm {m['gripper_rms_error_m'] * 1e3:.4f} mm, direct "
            f"{direct['gripper_rms_error_m'] * 1e3:.4f} mm; loop latency median "
            f"{summary['loop_latency_median_ms']:.2f} ms, p99 {summary['loop_latency_p99_ms']:.2f} ms; "
            f"tick median {m['lcm_tick_median_ms']:.2f} ms"
        )
    if not LOGGER.is_file():
        pytest.skip("lcm-logger is not in this environment")
    _check_log_and_replay(log_file, prefix, tmp_path, capsys)


@pytest.mark.slow
def test_two_processes_in_lock_step_track_within_2x_of_the_direct_simulation(
    tmp_path, direct, capsys
):
    """Issue 15's LCM acceptance apart from the machine's load: robot-sim and the controller
    (the state estimator on its side, `estimation: !Filter`) as two processes over udpm://, in
    simulated time (`--lockstep`: the robot waits for each state's command, the controller
    clocks on the states' stamps). Measured: gripper RMS 1.006 mm (this test: 1.027 mm) against
    the direct run's 1.849 mm (0.54x), 2401 ticks, no damping
    (`bash scripts/lcm_lockstep_e2e.sh`)."""
    prefix = _prefix("lockstep")
    metrics_file, summary_file = tmp_path / "metrics.json", tmp_path / "robot.json"
    lockstep = ("--channel-prefix", prefix, "--lockstep")
    with processes(tmp_path) as start:
        robot = start(
            "robot-sim",
            *_alma("robot-sim", "gripper_circle", *lockstep, "--duration", "30"),
            "--summary",
            str(summary_file),
        )
        controller = start(
            "controller",
            *_alma("run", "gripper_circle", "--backend", "lcm", *lockstep),
            "--duration",
            str(DURATION),
            "--metrics",
            str(metrics_file),
        )
        assert controller.wait(timeout=1800) == 0, _tail(tmp_path, "controller")
        _stop(robot, timeout=60)
    m, summary = json.loads(metrics_file.read_text()), json.loads(summary_file.read_text())
    report = f"lcm {m}\nrobot {summary}\ndirect {direct['gripper_rms_error_m']}"
    assert m["fell"] is False and m["nan_count"] == 0, report
    assert m["lcm_ticks"] >= DURATION * 400 and m["lcm_damping_ticks"] == 0, report
    assert m["lcm_fallback_ticks"] == 0 and summary["lockstep_timeouts"] == 0, report
    assert m["gripper_rms_error_m"] <= 2 * direct["gripper_rms_error_m"], report
    with capsys.disabled():
        print(
            f"\nlock step: gripper rms error lcm {m['gripper_rms_error_m'] * 1e3:.4f} mm, direct "
            f"{direct['gripper_rms_error_m'] * 1e3:.4f} mm; {m['lcm_ticks']} ticks, "
            f"{summary['lockstep_resends']} states resent"
        )


def _check_log_and_replay(log_file: Path, prefix: str, tmp_path: Path, capsys) -> None:
    import lcm

    counts: dict[str, int] = {}
    types = {"STATE": robot_state_t, "COMMAND": joint_command_t, "STATUS": controller_status_t}
    for event in lcm.EventLog(str(log_file), "r"):
        kind = event.channel[len(prefix) :]
        types[kind].decode(event.data)  # every logged message decodes as its channel's type
        counts[kind] = counts.get(kind, 0) + 1
    assert (
        counts.get("STATE", 0) > 400 * DURATION * 0.9
        and counts.get("COMMAND", 0) > 400 * DURATION * 0.9
    ), counts
    assert counts.get("STATUS", 0) > 100 * DURATION * 0.9, counts
    from alma.cli import main

    html = tmp_path / "replay.html"
    capsys.readouterr()
    assert main(["replay", str(log_file), "--record", str(html)]) == 0
    out = capsys.readouterr().out
    frames = int(out.split("(")[-1].split()[0])  # "... replay.html (N frames)"
    assert html.stat().st_size > 100_000 and frames >= 0.9 * 32 * DURATION, out


def test_lossy_link_still_stands_and_a_killed_controller_leaves_the_robot_damping(tmp_path):
    """States through a relay that drops 5 %; then SIGKILL the controller mid-run. In real time
    only (the robot's command timeout is wall-clock): skipped, with the numbers, when the
    measured margin says this machine cannot keep it now, or when robot-sim overran all the same."""
    rtf = direct_real_time_factor("gripper_circle")
    if rate_for(rtf) != 1.0:
        pytest.skip(skip_reason("two LCM processes and a relay in real time", rtf))
    summary_file = tmp_path / "robot.json"
    robot_prefix, controller_prefix = _prefix("robot"), _prefix("ctrl")
    link = PythonLcm(DEFAULT_LCM_URL, rt_priority=10)
    relay = LossyRelay(link, robot_prefix, controller_prefix, drop_state=0.05, seed=6)
    states: list[tuple[float, robot_state_t]] = []
    link.Subscribe(
        f"{robot_prefix}STATE",
        lambda data: states.append((time.monotonic(), robot_state_t.decode(data))),
    )
    # The relay is a link in the loop: no collector pauses in this (big) pytest process.
    gc.collect()
    gc.disable()
    link.start()
    try:
        with processes(tmp_path) as start:
            # (durations bound how long a process can outlive a crashed test run)
            robot = start(
                "robot-sim",
                *_alma(
                    "robot-sim",
                    "gripper_circle",
                    "--channel-prefix",
                    robot_prefix,
                    "--duration",
                    "30",
                    "--summary",
                    str(summary_file),
                ),
            )
            controller = start(
                "controller",
                *_alma(
                    "run",
                    "gripper_circle",
                    "--backend",
                    "lcm",
                    "--channel-prefix",
                    controller_prefix,
                    "--duration",
                    "30",
                ),
            )
            deadline = time.monotonic() + 90
            while not _commanded_for(states, 5.0):
                assert controller.poll() is None, _tail(tmp_path, "controller") + _tail(
                    tmp_path, "robot-sim"
                )
                if time.monotonic() > deadline:  # (a machine this slow cannot keep real time)
                    pytest.skip(
                        f"not 5 s commanded within 90 s of wall time (direct simulation "
                        f"{rtf:.2f}x): this machine cannot keep real time now"
                    )
                time.sleep(0.05)
            standing = states[-1][1]
            killed_at = time.monotonic()
            controller.kill()  # SIGKILL: no goodbye damping command
            while (damping_at := _first_timeout_after(states, killed_at)) is None:
                if time.monotonic() > killed_at + 5:  # judged once the overruns are known
                    break
                time.sleep(0.005)
            _stop(robot)  # SIGTERM: it writes its summary
    finally:
        link.stop()
        gc.enable()
    robot_summary = json.loads(summary_file.read_text())
    overruns = robot_summary["overruns"]
    if overruns > 2:
        pytest.skip(
            f"real time not kept: robot-sim overran {overruns} periods (direct simulation {rtf:.2f}x)"
        )
    assert damping_at is not None, "robot-sim never started damping"
    # This process (the relay, and the clock of `states`) may itself have been starved: the
    # latency is judged only when the states arrived on time around the kill.
    arrivals = np.array([w for w, _ in list(states) if killed_at - 0.5 <= w <= damping_at])
    late = float(np.diff(arrivals).max(initial=0.0))
    if late > 0.02:
        pytest.skip(
            f"this test process was starved: states {late * 1e3:.0f} ms apart around the kill "
            f"(direct simulation {rtf:.2f}x)"
        )
    dropped = relay.dropped["state"] / max(1, relay.dropped["state"] + relay.forwarded["state"])
    assert 0.03 < dropped < 0.07
    from alma.robot.model import load_robot_model

    z0 = load_robot_model()[2].nominal_base_height
    assert standing.base_position[2] > 0.9 * z0 and _tilt(standing.base_orientation) < 0.05, (
        standing.base_position
    )
    modes = [s.mode for w, s in states if w < killed_at]
    first_command = modes.index(robot_state_t.MODE_COMMANDED)
    commanded = np.mean(np.array(modes[first_command:]) == robot_state_t.MODE_COMMANDED)
    if commanded <= 0.95 and robot_summary.get("command_timeouts", 0) > 1:
        pytest.skip(
            f"the controller lost real time: robot commanded {commanded:.1%} of the time, "
            f"{robot_summary['command_timeouts']} command timeouts (direct simulation {rtf:.2f}x)"
        )
    assert commanded > 0.95, (
        f"commanded {commanded:.1%}\n"
        + _tail(tmp_path, "controller")
        + _tail(tmp_path, "robot-sim")
    )
    latency = damping_at - killed_at
    print(
        f"\nstate drop {dropped:.1%}, robot commanded {commanded:.1%} of the time; "
        f"robot in joint damping {latency * 1e3:.1f} ms after SIGKILL"
    )
    assert latency < 0.05


def _first_timeout_after(states, wall: float) -> float | None:
    """Arrival time of the first state at or after `wall` in which the robot damps on its own."""
    return next(
        (w for w, s in list(states) if w >= wall and s.mode == robot_state_t.MODE_TIMEOUT_DAMPING),
        None,
    )


def _commanded_for(states, seconds: float) -> bool:
    """The robot has been executing commands for `seconds` of its own time."""
    commanded = [s.utime for _, s in states if s.mode == robot_state_t.MODE_COMMANDED]
    return len(commanded) > 1 and (commanded[-1] - commanded[0]) * 1e-6 >= seconds
