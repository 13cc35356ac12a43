"""`alma` command line: list | run | describe | diagram | bench | robot-sim | replay.  (`python -m alma` is the same.)"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from pydrake.geometry import Meshcat

from alma.bench.estimator import bench_estimator
from alma.bench.loop import bench_sim, bench_wbc
from alma.bench.planner import bench_planner
from alma.bench.report import bench_all, write
from alma.campaign.command import add_command as add_campaign
from alma.describe import describe
from alma.diagram import build
from alma.run import RunOptions, run
from alma.scenario import (
    Scenario,
    ScenarioBuildError,
    ScenarioError,
    load_scenario,
    resolve_scenario_path,
    shipped_scenarios,
)
from alma.station.lcm import cli as lcm_cli
from alma.station.lcm.cli import LCM_DIAGRAMS
from alma.station.lcm.loop import LcmTimeout
from alma.station.lcm.station import offline_lcm
from alma.viz.diagram_export import write_diagram

EXIT_USAGE = 2


def _scenario(name: str | None):
    """A shipped scenario's name or a YAML path; None: the schema's defaults (what `alma replay`
    draws without --scenario)."""
    return load_scenario(name) if name is not None else Scenario(name="replay")


def cmd_list(args) -> int:
    for name, path in shipped_scenarios().items():
        print(f"{name:24s} {load_scenario(str(path)).description}")
    return 0


def cmd_run(args) -> int:
    scenario = _scenario(args.scenario)
    problem = lcm_cli.setup_run(scenario, args)
    if problem:
        print(f"alma run: {problem}", file=sys.stderr)
        return EXIT_USAGE
    out = Path(args.out) if args.out else None
    record = (
        Path(args.record)
        if args.record
        else (out / "replay.html" if out and scenario.outputs.record else None)
    )
    if scenario.backend == "lcm":
        record = None  # no scene on this side: lcm-logger + `alma replay` record the robot
    metrics = (
        Path(args.metrics)
        if args.metrics
        else (out / "metrics.json" if out and scenario.outputs.metrics else None)
    )
    diagram_dir = out if out and scenario.outputs.diagram else None
    meshcat = None
    if args.meshcat:
        meshcat = Meshcat()
        print(f"Meshcat: {meshcat.web_url()}", flush=True)
    result = run(
        scenario,
        RunOptions(
            duration=args.duration,
            meshcat=meshcat,
            realtime=args.realtime,
            record=record,
            metrics=metrics,
            diagram_dir=diagram_dir,
            gamepad=args.gamepad,
        ),
    )
    m = result.metrics
    print(
        f"{scenario.name}: {m['sim_time_s']:.2f} s simulated in {m['wall_time_s']:.2f} s "
        f"(real-time factor {m['real_time_factor']:.2f}); fell={m['fell']}, "
        f"height drift {m['max_base_height_drift_m'] * 1000:.1f} mm, "
        f"max |τ_d|/limit {m['max_torque_demand_ratio']:.2f} ({m['clamp_ticks']} clamp ticks)"
    )
    extras = [
        f"{key} {m[key]:.4g}"
        for key in (
            "com_rms_error_m",
            "torso_rms_error_rad",
            "gripper_rms_error_m",
            "gripper_rms_error_rad",
            "wrench_tracking_rel_error",
            "velocity_tracking_rms_error",
            "qp_failures",
            "fallback_ticks",
            "lcm_ticks",
            "lcm_damping_ticks",
            "lcm_fallback_ticks",
            "lcm_tick_median_ms",
        )
        if key in m
    ]
    if extras:
        print("  " + ", ".join(extras))
    for kind, path in result.outputs.items():
        print(f"  {kind:12s} {path}")
    if args.meshcat and not args.no_wait and sys.stdin.isatty():
        input("Press Enter to quit (Meshcat stays up until then) ")
    return 0


def cmd_describe(args) -> int:
    print(describe(_scenario(args.scenario)))
    return 0


def cmd_diagram(args) -> int:
    names = list(shipped_scenarios()) if args.all else [args.scenario]
    if not names or names == [None]:
        print("alma diagram: give a SCENARIO or --all", file=sys.stderr)
        return EXIT_USAGE

    jobs = [(name, args.backend or None) for name in names]
    if args.all and not args.backend:
        jobs += [(name, "lcm") for name in LCM_DIAGRAMS]
    for name, backend in jobs:
        scenario = _scenario(name)
        lcm, label = None, scenario.name
        if (backend or scenario.backend) == "lcm":
            lcm, label = offline_lcm(scenario.lcm.url), f"{scenario.name}_lcm"
        dot, svg = write_diagram(
            build(scenario, backend=backend, lcm=lcm).diagram, Path(args.out), label
        )
        print(f"{label}: {svg or dot}")
    return 0


def cmd_bench(args) -> int:
    if args.what == "sim":
        results = bench_sim(args.scenario, args.duration, args.repeats)
    elif args.what == "wbc":
        if args.compare_solvers:
            results = {s: bench_wbc(args.ticks, s, "python") for s in ("quadprog", "daqp")}
            ratio = results["daqp"]["tick_median_us"] / results["quadprog"]["tick_median_us"]
            print(f"daqp / quadprog median tick time: {ratio:.2f} (same run)")
            results["daqp_over_quadprog"] = ratio
        else:
            results = bench_wbc(args.ticks, args.solver, args.backend)
    elif args.what == "all":
        results = bench_all(quick=args.quick)
        print(
            write(
                results,
                None,
                Path(args.markdown) if args.markdown else None,
                Path(args.readme) if args.readme else None,
            )
        )
    elif args.what == "estimator":
        results = bench_estimator(args.ticks, args.scenario if args.scenario != "stand" else "trot")
    elif args.what == "planner":
        results = bench_planner(
            args.replans, tuple(args.horizons), args.trot_duration, args.foothold_calls, args.solver
        )
    else:  # pragma: no cover - argparse restricts choices
        return EXIT_USAGE
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0


def make_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="alma",
        description="ALMA on Drake: locomotion and manipulation for ANYmal B + Kinova Jaco2 "
        "(Bellicoso et al., ICRA 2019). Scenarios are typed YAML: a shipped name (see `alma list`) or a path.",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    s = sub.add_parser("list", help="list the shipped scenarios")
    s.set_defaults(func=cmd_list)

    s = sub.add_parser("run", help="simulate a scenario; write replay, diagram and metrics")
    s.add_argument("scenario", metavar="SCENARIO", help="shipped scenario name or YAML path")
    s.add_argument("--duration", type=float, help="simulated seconds (default: the scenario's)")
    s.add_argument(
        "--meshcat", action="store_true", help="start Meshcat, print its URL and show the run live"
    )
    s.add_argument(
        "--no-wait", action="store_true", help="with --meshcat: exit at the end instead of waiting"
    )
    s.add_argument("--realtime", action="store_true", help="pace the simulation at real time")
    s.add_argument(
        "--gamepad",
        action="store_true",
        help="with --meshcat and a locomotion scenario: sticks command vx, vy, yaw rate; button A toggles stand/gait",
    )
    s.add_argument("--record", metavar="PATH.html", help="write a self-contained Meshcat replay")
    s.add_argument("--metrics", metavar="PATH.json", help="write the run's metrics as flat JSON")
    s.add_argument(
        "--out", metavar="DIR", help="write replay.html, metrics.json and the diagram here"
    )
    lcm_cli.add_run_flags(s)
    s.set_defaults(func=cmd_run)

    s = sub.add_parser(
        "describe", help="print a scenario's control hierarchy (levels, tasks, gains) and blocks"
    )
    s.add_argument("scenario", metavar="SCENARIO", help="shipped scenario name or YAML path")
    s.set_defaults(func=cmd_describe)

    s = sub.add_parser("diagram", help="export a scenario's diagram as NAME.dot and NAME.svg")
    s.add_argument(
        "scenario", metavar="SCENARIO", nargs="?", help="shipped scenario name or YAML path"
    )
    s.add_argument("--all", action="store_true", help="every shipped scenario")
    s.add_argument(
        "--out", metavar="DIR", default="diagrams", help="output folder (default: diagrams)"
    )
    s.add_argument(
        "--backend",
        choices=["sim", "lcm"],
        help="the station (default: the scenario's; --all adds the lcm diagram of "
        f"{', '.join(lcm_cli.LCM_DIAGRAMS)}); lcm diagrams are named NAME_lcm",
    )
    s.set_defaults(func=cmd_diagram)

    s = sub.add_parser("bench", help="benchmarks that print numbers (no pass/fail)")
    s.add_argument(
        "what",
        choices=["sim", "wbc", "planner", "estimator", "all"],
        help="sim: real-time factor of a scenario's simulation; wbc: per-tick cost of the whole-body controller; "
        "planner: COM re-plan cost against the horizon, foothold QP, trot real-time factor"
        "; estimator: the state estimator's tick (numpy reference, compiled core)",
    )
    s.add_argument("--scenario", default="stand")
    s.add_argument("--duration", type=float, default=5.0, help="simulated seconds per repeat")
    s.add_argument("--repeats", type=int, default=3)
    s.add_argument("--ticks", type=int, default=2000, help="wbc: controller ticks to time")
    s.add_argument(
        "--solver",
        choices=["quadprog", "daqp"],
        help="wbc, planner: QP solver (default: the scenario's, the planner's)",
    )
    s.add_argument(
        "--compare-solvers", action="store_true", help="wbc: quadprog and daqp in the same run"
    )
    s.add_argument(
        "--backend",
        choices=["native", "python"],
        default="native",
        help="wbc: the compiled core (alma._native) or the Python reference (default: native)",
    )
    s.add_argument(
        "--replans", type=int, default=200, help="planner: COM re-plans per horizon (50 Hz)"
    )
    s.add_argument(
        "--horizons",
        type=float,
        nargs="+",
        default=[0.5, 1.0, 2.0, 4.0],
        metavar="CYCLES",
        help="planner: COM horizons in gait cycles",
    )
    s.add_argument(
        "--trot-duration",
        type=float,
        default=4.0,
        help="planner: simulated seconds of the trot scenario (0: skip)",
    )
    s.add_argument(
        "--foothold-calls", type=int, default=500, help="planner: foothold QP calls timed"
    )
    s.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    s.add_argument("--markdown", metavar="PATH", help="all: also write the Markdown table")
    s.add_argument(
        "--readme", metavar="PATH", help="all: rewrite the performance block of this README"
    )
    s.add_argument("--quick", action="store_true", help="all: small sizes (a smoke run)")
    s.set_defaults(func=cmd_bench)

    lcm_cli.add_commands(sub, _scenario)

    add_campaign(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    try:
        return args.func(args)
    except ScenarioError as e:
        print(f"alma: {e}", file=sys.stderr)
        return EXIT_USAGE
    except ScenarioBuildError as e:  # loaded, but a system refused it while the diagram was built
        name = getattr(args, "scenario", None)
        print(
            f"alma: {resolve_scenario_path(name)}: {e}" if name else f"alma: {e}", file=sys.stderr
        )
        return EXIT_USAGE
    except _lcm_errors() as e:
        print(f"alma: {e}", file=sys.stderr)
        return 1


def _lcm_errors() -> tuple:
    """Errors of the LCM link that deserve one line, not a traceback."""
    return (LcmTimeout,)


if __name__ == "__main__":
    sys.exit(main())
