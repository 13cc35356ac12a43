"""The LCM loop's round trip, as `alma bench all` reports it: `bench_lcm(quick)`.

Measured as `tests/station/test_lcm_e2e.py` runs the link: `alma robot-sim gripper_circle`
and `alma run gripper_circle --backend lcm` as two processes on the default udpm URL (ttl=0:
this machine only) with a channel prefix of their own, both at `--rt-priority 10`, in real
time, for `QUICK_S` (2 s) or `FULL_S` (10 s) of the robot's time.

- `round_trip_*`: from a state going out to the command computed from it being taken on
  the robot, in wall-clock time (robot-sim's `loop_latency_*`, see `alma.station.lcm.robot_sim`).
  robot-sim takes commands between its 1 ms plant steps, so this includes the wait for the
  next step, when the command can act — up to 1 ms more than the datagram's own trip.
- `controller_tick_*`: the controller's compute time per state (`lcm_tick_*`).

Every process is killed on the way out, whatever happens. A benchmark: it prints numbers
and judges nothing.

    python -m alma.station.lcm.bench [--quick]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

from alma.common.realtime import machine
from alma.station.lcm.config import DEFAULT_LCM_URL

SCENARIO = "gripper_circle"
QUICK_S, FULL_S = 2.0, 10.0  # s of the robot's time, controlled
RT_PRIORITY = 10
ROBOT_BOUND_S = 60.0  # robot-sim's --duration: how long it could outlive a crashed bench
START_TIMEOUT_S = 120.0  # both processes loading Drake and building on a loaded machine


def bench_lcm(quick: bool = False) -> dict:
    """Round trip state → command on the robot (median, p99, samples), the controller's tick,
    and whether both kept real time (robot overruns, controller re-anchors)."""
    duration = QUICK_S if quick else FULL_S
    prefix = f"BENCH{os.getpid()}_{uuid.uuid4().hex[:6]}_"
    with tempfile.TemporaryDirectory(prefix="alma_lcm_bench_") as tmp:
        out = Path(tmp)
        summary, metrics = _run_pair(out, prefix, duration)
    results = {
        "machine": machine(),
        "scenario": SCENARIO,
        "lcm_url": DEFAULT_LCM_URL,
        "duration_s": duration,
        "round_trip_median_ms": summary["loop_latency_median_ms"],
        "round_trip_p99_ms": summary["loop_latency_p99_ms"],
        "round_trip_samples": summary["loop_latency_samples"],
        "controller_tick_median_ms": metrics["lcm_tick_median_ms"],
        "controller_tick_p99_ms": metrics["lcm_tick_p99_ms"],
        "controller_ticks": metrics["lcm_ticks"],
        "robot_commands_received": summary["commands_received"],
        "robot_fraction_commanded": summary["fraction_commanded"],
        "robot_overruns": summary["overruns"],
        "controller_resyncs": metrics["lcm_resyncs"],
        "controller_damping_ticks": metrics["lcm_damping_ticks"],
    }
    print(table(results), flush=True)
    return results


def table(r: dict) -> str:
    kept = r["robot_overruns"] == 0 and r["controller_resyncs"] == 0
    rows = (
        ("round trip: state sent → its command taken", "round_trip"),
        ("controller tick", "controller_tick"),
    )
    return "\n".join(
        [
            f"LCM loop: {r['scenario']} over {r['lcm_url']}, {r['duration_s']:g} s in real time, "
            f"{r['round_trip_samples']} round trips; robot overruns {r['robot_overruns']}, controller re-anchors "
            f"{r['controller_resyncs']}{'' if kept else ' (real time not kept)'}",
            f"  {'(ms)':<42}{'median':>8}{'p99':>8}",
            *(
                f"  {label:<42}{_fmt(r[f'{key}_median_ms'])}{_fmt(r[f'{key}_p99_ms'])}"
                for label, key in rows
            ),
        ]
    )


def _fmt(x: float | None) -> str:
    return f"{'–':>8}" if x is None or not math.isfinite(x) else f"{x:>8.2f}"


def _alma(*args: str) -> list[str]:
    return [sys.executable, "-m", "alma", *args, "--rt-priority", str(RT_PRIORITY)]


def _run_pair(out: Path, prefix: str, duration: float) -> tuple[dict, dict]:
    """Starts robot-sim and the controller, waits for the controller's run, stops the robot;
    (robot summary, controller metrics). Each process runs in a session of its own, and
    whatever is still running on the way out is killed with its group."""
    summary_file, metrics_file = out / "robot.json", out / "metrics.json"
    started: list[subprocess.Popen] = []

    def start(name: str, command: list[str]) -> subprocess.Popen:
        with (out / f"{name}.log").open("w") as log:
            proc = subprocess.Popen(
                command,
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
            )
        started.append(proc)
        return proc

    try:
        robot = start(
            "robot-sim",
            _alma(
                "robot-sim",
                SCENARIO,
                "--channel-prefix",
                prefix,
                "--duration",
                str(ROBOT_BOUND_S),
                "--wait-timeout",
                str(START_TIMEOUT_S),
                "--summary",
                str(summary_file),
            ),
        )
        controller = start(
            "controller",
            _alma(
                "run",
                SCENARIO,
                "--backend",
                "lcm",
                "--channel-prefix",
                prefix,
                "--duration",
                str(duration),
                "--metrics",
                str(metrics_file),
            ),
        )
        try:
            rc = controller.wait(timeout=START_TIMEOUT_S + 3 * duration)
        except subprocess.TimeoutExpired:
            rc = None
        if rc != 0:
            raise RuntimeError(
                f"alma run --backend lcm {'timed out' if rc is None else f'exited {rc}'}\n"
                + _tails(out)
            )
        robot.terminate()  # SIGTERM: robot-sim ends its run and writes its summary
        robot.wait(timeout=30)
        if not summary_file.is_file() or not metrics_file.is_file():
            raise RuntimeError("robot-sim or the controller wrote no results\n" + _tails(out))
        return json.loads(summary_file.read_text()), json.loads(metrics_file.read_text())
    finally:
        for proc in started:
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)  # the session started for it
                except ProcessLookupError:
                    pass
        for proc in started:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass


def _tails(out: Path) -> str:
    return "\n".join(f"--- {p.name}\n{p.read_text()[-2000:]}" for p in sorted(out.glob("*.log")))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m alma.station.lcm.bench", description=__doc__.split("\n")[0]
    )
    parser.add_argument(
        "--quick", action="store_true", help=f"{QUICK_S:g} s instead of {FULL_S:g} s"
    )
    parser.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    results = bench_lcm(quick=args.quick)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1) + "\n")
    print(f"({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
