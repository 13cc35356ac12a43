"""Where a closed loop spends its time: cProfile of a scenario's simulation, by component.

    python -m alma.bench.profile [SCENARIO ...] [--duration 2] [--top 15] [--out DIR]

Builds each scenario's diagram and initializes it as `alma run` does, then profiles only
`Simulator.AdvanceTo` over `--duration` simulated seconds. Each function's own time goes to its
component (`alma/planning/locomotion.py` -> `alma/planning/locomotion`); the own time of a
built-in (numpy, Drake's bindings) goes to the component that called it, and what is left in
`AdvanceTo` itself is Drake's C++ (the plant's step, the framework). Prints the shares and the
top functions by cumulative time; `--out DIR` also writes DIR/SCENARIO.prof for `pstats`/snakeviz.
A benchmark: it prints numbers and never fails on them (cProfile slows Python code ~1.5-2x, so
compare shares within one run, not against a real-time factor measured without it).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time
from collections import defaultdict
from pathlib import Path

from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from alma.diagram import build
from alma.scenario import load_scenario

WALKING = ("trot", "fixed_gripper_trot", "pace", "door", "payload_human")
DRAKE_CPP = "drake C++ (plant step, framework)"


def component(filename: str) -> str | None:
    """`.../alma/control/wbc.py` -> `alma/control/wbc`; built-ins -> None; others: the package."""
    if filename.startswith("~") or filename.startswith("<"):
        return None
    parts = Path(filename).with_suffix("").parts
    if "alma" in parts:
        i = len(parts) - 1 - parts[::-1].index("alma")
        return "/".join(parts[i : i + 3])
    if "site-packages" in parts:
        i = parts.index("site-packages")
        return parts[i + 1] if i + 1 < len(parts) else "site-packages"
    return "python stdlib"


def shares(stats: pstats.Stats) -> dict[str, float]:
    """Own time [s] per component (module docstring)."""
    out: dict[str, float] = defaultdict(float)
    for (filename, _, name), (_, _, tt, _, callers) in stats.stats.items():
        own = component(filename)
        if own is not None:
            out[own] += tt
            continue
        if "AdvanceTo" in name:
            out[DRAKE_CPP] += tt
            continue
        for (c_file, _, c_name), (_, _, c_tt, _) in callers.items():
            group = component(c_file)
            out[group or (DRAKE_CPP if "AdvanceTo" in c_name else "built-in")] += c_tt
    return dict(out)


def profile_scenario(name: str, duration: float) -> tuple[pstats.Stats, float]:
    """cProfile of `AdvanceTo(duration)` of `name`'s diagram; returns (stats, wall seconds)."""

    scenario = load_scenario(name)
    built = build(scenario)
    simulator = Simulator(built.diagram)
    ApplySimulatorConfig(scenario.simulator, simulator)
    for monitor in built.monitors:
        monitor.attach(simulator)
    simulator.Initialize()
    profiler = cProfile.Profile()
    start = time.perf_counter()
    profiler.enable()
    simulator.AdvanceTo(simulator.get_context().get_time() + duration)
    profiler.disable()
    wall = time.perf_counter() - start
    return pstats.Stats(profiler), wall


def report(name: str, stats: pstats.Stats, wall: float, duration: float, top: int) -> dict:
    own = shares(stats)
    total = sum(own.values()) or 1.0
    ranked = sorted(own.items(), key=lambda kv: -kv[1])
    print(f"\n== {name}: {duration:g} s simulated in {wall:.1f} s under cProfile")
    for group, tt in ranked[:12]:
        print(f"  {100 * tt / total:5.1f} %  {tt:7.2f} s  {group}")
    rows = sorted(stats.stats.items(), key=lambda kv: -kv[1][3])
    print(f"  top {top} by cumulative time:")
    for (filename, line, fn), (_, nc, tt, ct, _) in rows[:top]:
        where = component(filename) or "built-in"
        print(f"    {ct:7.2f} s cum {tt:6.2f} s own {nc:8d} calls  {where}:{line} {fn}")
    return {"wall_s": wall, "shares": {g: tt / total for g, tt in ranked}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenarios", nargs="*", default=list(WALKING))
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--top", type=int, default=15)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    for name in args.scenarios:
        stats, wall = profile_scenario(name, args.duration)
        if args.out:
            args.out.mkdir(parents=True, exist_ok=True)
            stats.dump_stats(str(args.out / f"{name}.prof"))
        report(name, stats, wall, args.duration, args.top)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
