"""Soak: trot for minutes on a random walk of velocity commands and gait switches, gripper held.

The scenario is `gait_transitions` with its command schedule replaced by a seeded random walk:
segments of 2-5 s, each a gait (trot, pace, static walk or stand) and a velocity command drawn
within what that gait is shipped with (trot: v_x in [-0.2, 0.5] m/s, v_y in ±0.2 m/s, yaw rate
±0.4 rad/s; pace: v_x in [0, 0.3] m/s, yaw rate ±0.2 rad/s; static walk: v_x in [0, 0.15] m/s), and
`gripper: {frame: B}`: the gripper reference holds the gripper's pose in the torso frame the
whole time (the gripper task on).

The simulation advances a minute at a time. After each chunk the logs are judged (a fall on the
true state, the WBC's fallback and QP-failure counts, τ_d against the limits) and then cleared,
so the run's memory is the stack's own: the resident set size is read at the end of every chunk,
and so are the chunk's wall time and this process's CPU time (`time.process_time`). The tick's
cost is judged on the CPU time: on a shared machine the wall time measures the neighbours' load
as much as the stack, while the CPU time per simulated second grows only if the stack's own work
does. Both are written.

Acceptance (`make soak`, exit 1 if any fails): no fall, no fallback, resident memory growth from
the end of the first chunk to the end of the last ≤ 5 MB, and the last chunk's CPU time per
simulated second within 10 % of the first's. `--short` (the default suite's form) is 20 s in chunks of 5 s.
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import time
from pathlib import Path

from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Diagram
from pydrake.systems.primitives import VectorLogSink

from alma.diagram import build
from alma.manipulation.config import GripperReferenceConfig
from alma.metrics.state import compute_metrics
from alma.metrics.wbc import compute_wbc_metrics
from alma.planning.config import VelocityCommand
from alma.scenario import load_scenario

NAME = "soak"
MAX_RSS_GROWTH_MB = 5.0
MAX_SLOWDOWN = 0.10
# gait -> (v_x range, v_y half-range, yaw-rate half-range, weight of drawing it)
GAITS = {
    "trot": ((-0.2, 0.5), 0.2, 0.4, 0.5),
    "pace": ((0.0, 0.3), 0.0, 0.2, 0.2),
    "static_walk": ((0.0, 0.15), 0.0, 0.0, 0.15),
    "stand": ((0.0, 0.0), 0.0, 0.0, 0.15),
}


def random_walk(duration: float, seed: int) -> list[VelocityCommand]:
    """Stand for 1 s, then segments of 2-5 s, each a gait and a command (module docstring)."""
    rng = random.Random(seed)
    names = list(GAITS)
    weights = [GAITS[g][3] for g in names]
    commands, t = [VelocityCommand(t=0.0, gait="stand")], 1.0
    while t < duration:
        gait = rng.choices(names, weights)[0]
        (lo, hi), vy, yaw, _ = GAITS[gait]
        commands.append(
            VelocityCommand(
                t=round(t, 3),
                vx=rng.uniform(lo, hi),
                vy=rng.uniform(-vy, vy),
                yaw_rate=rng.uniform(-yaw, yaw),
                gait=gait,
            )
        )
        t += rng.uniform(2.0, 5.0)
    return commands


def soak_scenario(duration: float, seed: int):
    s = load_scenario("gait_transitions")
    s.name, s.duration = NAME, duration
    s.description = (
        f"soak: {duration:g} s of random velocity commands and gait switches, gripper held in B"
    )
    s.locomotion.commands = random_walk(duration, seed)
    s.gripper = GripperReferenceConfig(frame="B")
    return s


def rss_mb() -> float:
    """This process's resident set size (VmRSS), MB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS in /proc/self/status")


def _logs(built) -> list:
    """Every `VectorLogSink` in the diagram (the run's logs, the estimator's, the meters'): a
    sink this misses would grow with the run and show as the stack's memory."""
    return _sinks(built.diagram)


def _sinks(diagram: Diagram) -> list:
    found = []
    for system in diagram.GetSystems():
        if isinstance(system, VectorLogSink):
            found.append(system)
        elif isinstance(system, Diagram):
            found.extend(_sinks(system))
    return found


def judge_chunk(scenario, built, context, wall: float) -> dict:
    """The chunk's verdict from its logs (then cleared): fall, fallbacks, torques."""
    judged = built.judged_state_log.FindLog(context)
    demand = built.demand_log.FindLog(context).data() if built.demand_log is not None else None
    m = compute_metrics(
        built.station.model,
        judged.sample_times(),
        judged.data(),
        built.torque_log.FindLog(context).data(),
        wall,
        scenario.fall_height_fraction,
        scenario.fall_tilt_rad,
        demand,
    )
    wbc = compute_wbc_metrics(built, context)  # (the WBC's counters are totals since the start)
    return {
        "fell": bool(m["fell"]),
        "fallback_ticks": int(wbc["fallback_ticks"]),
        "qp_failures": int(wbc["qp_failures"]),
        "max_torque_demand_ratio": m["max_torque_demand_ratio"],
        "clamp_ticks": int(m["clamp_ticks"]),
    }


def soak(duration: float, chunk: float, seed: int) -> dict:
    scenario = soak_scenario(duration, seed)
    built = build(scenario)
    simulator = Simulator(built.diagram)
    ApplySimulatorConfig(scenario.simulator, simulator)
    for monitor in built.monitors:
        monitor.attach(simulator)
    context = simulator.get_mutable_context()
    simulator.Initialize()
    chunks, t = [], 0.0
    while t < duration - 1e-9:
        t_next = min(t + chunk, duration)
        start, cpu_start = time.perf_counter(), time.process_time()
        simulator.AdvanceTo(t_next)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
        verdict = judge_chunk(scenario, built, context, wall)
        for log in _logs(built):
            log.FindMutableLog(context).Clear()
        chunks.append(
            {
                "t_end_s": t_next,
                "wall_s": wall,
                "cpu_s": cpu,
                "real_time_factor": (t_next - t) / wall,
                "rss_mb": rss_mb(),
                **verdict,
            }
        )
        print(
            f"  t {t_next:6.1f} s: wall {wall:6.2f} s, cpu {cpu:6.2f} s, rss {chunks[-1]['rss_mb']:7.1f} MB, "
            f"fell {verdict['fell']}, fallback ticks {verdict['fallback_ticks']}",
            flush=True,
        )
        t = t_next
        if verdict["fell"]:
            break
    return summarize(chunks, duration, seed, scenario)


def summarize(chunks: list[dict], duration: float, seed: int, scenario) -> dict:
    first, last = chunks[0], chunks[-1]
    out = {
        "duration_s": duration,
        "seed": seed,
        "chunks": chunks,
        "gait_switches": len(scenario.locomotion.commands) - 1,
        "falls": sum(c["fell"] for c in chunks),
        "fallback_ticks": last["fallback_ticks"],
        "qp_failures": last["qp_failures"],
        "clamp_ticks": sum(c["clamp_ticks"] for c in chunks),
        "rss_growth_mb": last["rss_mb"] - first["rss_mb"],
        "wall_change": 0.0,
        "cpu_change": 0.0,
    }
    if len(chunks) > 1:  # per simulated second, last chunk against the first
        for key in ("wall", "cpu"):
            per_s = [
                c[f"{key}_s"] / (c["t_end_s"] - (chunks[i - 1]["t_end_s"] if i else 0.0))
                for i, c in enumerate(chunks)
            ]
            out[f"{key}_change"] = per_s[-1] / per_s[0] - 1.0
    out["passed"] = (
        out["falls"] == 0
        and out["fallback_ticks"] == 0
        and out["rss_growth_mb"] <= MAX_RSS_GROWTH_MB
        and out["cpu_change"] <= MAX_SLOWDOWN
    )
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--minutes", type=float, default=10.0, help="simulated minutes (default 10)")
    p.add_argument("--chunk", type=float, default=60.0, help="simulated seconds per judged chunk")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--short", action="store_true", help="20 s in chunks of 5 s (the default suite's form)"
    )
    p.add_argument("--out", default=f"out/{NAME}")
    args = p.parse_args(argv)
    duration, chunk = (20.0, 5.0) if args.short else (60.0 * args.minutes, args.chunk)
    result = soak(duration, chunk, args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(result, indent=2) + "\n")
    r = result
    verdict = "passed" if r["passed"] else "FAILED"
    print(
        f"{NAME}: {duration:g} s, {r['gait_switches']} command changes: falls {r['falls']}, "
        f"fallback ticks {r['fallback_ticks']}, rss growth {r['rss_growth_mb']:+.1f} MB "
        f"(≤ {MAX_RSS_GROWTH_MB:g}), CPU per simulated s last/first {r['cpu_change']:+.1%} "
        f"(≤ {MAX_SLOWDOWN:+.0%}; wall {r['wall_change']:+.1%}): {verdict}; "
        f"wrote {out}/metrics.json"
    )
    return 0 if result["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
