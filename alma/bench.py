"""Benchmarks print numbers; they never pass or fail. (`alma bench ...`)"""

from __future__ import annotations

import platform
import statistics
import time

from alma.realtime import freeze_heap
from alma.scenario import load_scenario


def machine() -> str:
    import os

    return f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"


def bench_sim(scenario_name: str = "stand", duration: float = 5.0, repeats: int = 3) -> dict:
    """Real-time factor of a scenario's closed-loop simulation (no visualisation)."""
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

    from alma.diagram import build

    scenario = load_scenario(scenario_name)
    rtfs, builds = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        built = build(scenario)
        simulator = Simulator(built.diagram)
        ApplySimulatorConfig(scenario.simulator, simulator)
        simulator.Initialize()
        t1 = time.perf_counter()
        simulator.AdvanceTo(duration)
        t2 = time.perf_counter()
        builds.append(t1 - t0)
        rtfs.append(duration / (t2 - t1))
    result = {
        "benchmark": "sim",
        "scenario": scenario.name,
        "machine": machine(),
        "sim_seconds_per_repeat": duration,
        "repeats": repeats,
        "real_time_factor_median": statistics.median(rtfs),
        "real_time_factor_all": rtfs,
        "build_s_median": statistics.median(builds),
        "plant_time_step_s": scenario.plant.time_step,
        "controller_rate_hz": scenario.controller.rate_hz,
    }
    print(f"alma bench sim — {scenario.name} on {result['machine']}")
    print(
        f"  plant dt {scenario.plant.time_step * 1e3:.1f} ms, controller {scenario.controller.rate_hz:.0f} Hz"
    )
    print(
        f"  real-time factor: median {result['real_time_factor_median']:.2f} "
        f"(runs: {', '.join(f'{r:.2f}' for r in rtfs)}), build {result['build_s_median']:.2f} s"
    )
    return result


def bench_wbc(ticks: int = 2000, solver: str | None = None, backend: str = "python") -> dict:
    """Per-tick cost of the whole-body controller in a closed-loop stand + gripper-circle run.

    The `gripper_circle` scenario is simulated for `ticks` controller ticks; every tick's
    split (dynamics terms, task assembly, each level's solve, total) is recorded from the
    controller's own timers. `backend` "native": the compiled core
    (`alma.control.native.NativeWholeBodyControlAdapter`) runs the loop, and its tick is timed
    whole from Python (packing the references, the C++ tick, the output); "python": the
    reference `WholeBodyControl` (its own timer).
    """
    import numpy as np
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

    from alma.diagram import build

    scenario = load_scenario("gripper_circle")
    if solver:
        scenario.controller.solver = solver
    built = build(scenario)
    controller = built.controller
    if backend == "native":
        from alma.control.native import NativeWholeBodyControlAdapter
        from alma.robot.model import load_robot_model

        plant, _, model = load_robot_model()
        controller.core = NativeWholeBodyControlAdapter(plant, model, scenario.controller)
    simulator = Simulator(built.diagram)
    ApplySimulatorConfig(scenario.simulator, simulator)
    simulator.Initialize()
    freeze_heap()
    samples = {"terms": [], "tasks": [], "solve": [], "total": [], "update": [], "core": []}
    levels: list[list[float]] = []
    paths: dict[str, int] = {}
    sizes = set()
    level_rows: dict[tuple, int] = {}
    original = controller.core.step

    def timed_step(q, u, refs, *args):
        if controller.last_update_s is not None:  # (the previous periodic update, whole)
            samples["update"].append(controller.last_update_s)
        t0 = time.perf_counter()
        out = original(q, u, refs, *args)
        if backend == "native":  # the whole call, from Python (and the C++ tick alone)
            out.timing["total"] = time.perf_counter() - t0
            samples["core"].append(out.timing.get("core", 0.0))
        for key in ("terms", "tasks", "solve", "total"):
            samples[key].append(out.timing.get(key, 0.0))
        levels.append(out.timing.get("levels", []))
        for k, path in enumerate(out.timing.get("paths", ())):
            paths[f"level {k + 1}: {path}"] = paths.get(f"level {k + 1}: {path}", 0) + 1
        return out

    controller.core.step = timed_step
    period = 1.0 / scenario.controller.rate_hz
    simulator.AdvanceTo(ticks * period)
    controller.core.step = original
    for solver_obj in controller.core._solvers.values():
        sizes.add(solver_obj.n)
    for assembled in controller.core._assemblies.values():
        for k, lv in enumerate(assembled):
            level_rows[(k + 1, lv.A.shape[0], lv.C.shape[0], lv.A.shape[1])] = 1

    def stats(values):
        v = np.asarray(values) * 1e6
        return {"median_us": float(np.median(v)), "p99_us": float(np.percentile(v, 99))}

    n_levels = max((len(lv) for lv in levels), default=0)
    per_level = [stats([lv[k] if k < len(lv) else 0.0 for lv in levels]) for k in range(n_levels)]
    result = {
        "benchmark": "wbc",
        "machine": machine(),
        "scenario": scenario.name,
        "solver": "eiquadprog" if backend == "native" else scenario.controller.solver,
        "backend": backend,
        "ticks": len(samples["total"]),
        "xi_sizes": sorted(sizes),
        "terms": stats(samples["terms"]),
        "tasks": stats(samples["tasks"]),
        "solve": stats(samples["solve"]),
        "levels": per_level,
        "level_sizes": [
            {"level": k, "equalities": me, "inequalities": mi, "n": n}
            for (k, me, mi, n) in sorted(level_rows)
        ],
        "paths": paths,
        "system_update": stats(samples["update"]),
        "core": stats(samples["core"]) if samples["core"] else None,
        "tick_median_us": stats(samples["total"])["median_us"],
        "tick_p99_us": stats(samples["total"])["p99_us"],
    }
    print(
        f"alma bench wbc — {backend} backend, {scenario.name}, {result['ticks']} ticks, solver {result['solver']}, "
        f"on {result['machine']}; ξ sizes {result['xi_sizes']}"
    )
    for size in result["level_sizes"]:
        print(
            f"  level {size['level']}: {size['equalities']} equalities, {size['inequalities']} inequalities"
            f" over n = {size['n']}"
        )
    print(f"  {'part':18s} {'median µs':>10s} {'p99 µs':>10s}")
    for name in ("terms", "tasks", "solve"):
        print(f"  {name:18s} {result[name]['median_us']:10.1f} {result[name]['p99_us']:10.1f}")
    for k, lv in enumerate(per_level):
        print(f"  {'  level ' + str(k + 1):18s} {lv['median_us']:10.1f} {lv['p99_us']:10.1f}")
    print(f"  {'total tick':18s} {result['tick_median_us']:10.1f} {result['tick_p99_us']:10.1f}")
    if result["core"]:
        print(
            f"  {'  C++ tick alone':18s} {result['core']['median_us']:10.1f} {result['core']['p99_us']:10.1f}"
            "   (the rest: references packed, outputs built, in Python)"
        )
    su = result["system_update"]
    print(
        f"  {'LeafSystem update':18s} {su['median_us']:10.1f} {su['p99_us']:10.1f}"
        "   (the tick + reading ports and references + writing state)"
    )
    print("  solve paths: " + ", ".join(f"{k} ×{v}" for k, v in sorted(paths.items())))
    print(
        f"  tick_median_us={result['tick_median_us']:.1f} tick_p99_us={result['tick_p99_us']:.1f}"
    )
    return result
