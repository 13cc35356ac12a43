"""Benchmarks print numbers; they never pass or fail. (`alma bench ...`)"""

from __future__ import annotations

import statistics
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from alma.common.realtime import freeze_heap, machine
from alma.control.references import PORT_SIZES, unpack
from alma.control.wbc_status import DIAGNOSTICS
from alma.diagram import build
from alma.scenario import PassiveController, load_scenario

PASSIVE = "passive"  # bench_sim's name for the plant alone: `stand` with zero torques (the floor)


def bench_sim(scenario_name: str = "stand", duration: float = 5.0, repeats: int = 3) -> dict:
    """Real-time factor of a scenario's closed-loop simulation (no visualisation);
    `PASSIVE`: the plant alone (the `stand` robot, zero torques), the floor of every RTF."""

    if scenario_name == PASSIVE:
        scenario = load_scenario("stand")
        scenario.controller = PassiveController()
        scenario.name = PASSIVE
    else:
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


def bench_wbc(ticks: int = 2000, solver: str | None = None, backend: str = "native") -> dict:
    """Per-tick cost of the whole-body controller in a closed-loop stand + gripper-circle run.

    The `gripper_circle` scenario is simulated with `backend` for `ticks` controller ticks.
    `tick` is the backend's pure step as the LeafSystem calls it, timed from Python (native: the
    binding's call, the C++ tick and its output tuple; python: the reference tick);
    `core` the C++ tick alone (its own timer; native only); `update` the whole LeafSystem update
    (reading ports and references, the tick, writing state), from the controller's `diagnostics`
    port (`wbc_status.DIAGNOSTICS`), and `glue` = update − tick. The split (dynamics terms, task
    assembly, each level's solve, the solve paths) is from the tick's own timers.
    """

    scenario = load_scenario("gripper_circle")
    scenario.controller.backend = backend
    if solver:
        scenario.controller.solver = solver
    built = build(scenario)
    controller = built.controller
    core = controller.core
    simulator = Simulator(built.diagram)
    ApplySimulatorConfig(scenario.simulator, simulator)
    simulator.Initialize()
    freeze_heap()
    samples = {"terms": [], "tasks": [], "solve": [], "total": [], "core": []}
    levels: list[list[float]] = []
    paths: dict[str, int] = {}
    name = "step_raw" if backend == "native" else "step"
    original = getattr(core, name)

    def timed(*args):  # (instrumentation of the bench only: the system reads none of it)
        t0 = time.perf_counter()
        res = original(*args)
        total = time.perf_counter() - t0
        if backend == "native":
            times, lv, ps = res[5], res[6] or [], res[7] or []
            timing = {"terms": times[0], "tasks": times[1], "solve": times[2], "core": times[3]}
        else:
            timing = res[0].timing
            lv, ps = timing.get("levels", []), timing.get("paths", ())
        for key in ("terms", "tasks", "solve", "core"):
            if key in timing:
                samples[key].append(timing[key])
        samples["total"].append(total)
        levels.append(lv)
        for k, path in enumerate(ps):
            paths[f"level {k + 1}: {path}"] = paths.get(f"level {k + 1}: {path}", 0) + 1
        return res

    setattr(core, name, timed)
    period = 1.0 / scenario.controller.rate_hz
    simulator.AdvanceTo(ticks * period)
    delattr(core, name)
    diag = built.logs["diagnostics"].FindLog(simulator.get_context()).data()
    update = diag[DIAGNOSTICS["update_s"], 1:]  # (the first sample: the initialization's tick)
    inputs = diag[DIAGNOSTICS["inputs_s"], 1:]
    iso = _isolated_update(controller, simulator.get_context(), original, backend)

    def stats(values):
        v = np.asarray(values) * 1e6
        if not v.size:
            return {"median_us": float("nan"), "p99_us": float("nan")}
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
        "terms": stats(samples["terms"]),
        "tasks": stats(samples["tasks"]),
        "solve": stats(samples["solve"]),
        "levels": per_level,
        "paths": paths,
        "core": stats(samples["core"]) if samples["core"] else None,
        "system_update": stats(update),
        "glue_median_us": stats(update)["median_us"] - stats(samples["total"])["median_us"],
        "tick_median_us": stats(samples["total"])["median_us"],
        "tick_p99_us": stats(samples["total"])["p99_us"],
        "update_median_us": stats(update)["median_us"],
        "update_p99_us": stats(update)["p99_us"],
        "inputs": stats(inputs),
        "isolated": iso,
    }
    print(
        f"alma bench wbc — {backend} backend, {scenario.name}, {result['ticks']} ticks, "
        f"solver {result['solver']}, on {result['machine']}"
    )
    print(f"  {'part':18s} {'median µs':>10s} {'p99 µs':>10s}")
    for key in ("terms", "tasks", "solve"):
        print(f"  {key:18s} {result[key]['median_us']:10.1f} {result[key]['p99_us']:10.1f}")
    for k, lv in enumerate(per_level):
        print(f"  {'  level ' + str(k + 1):18s} {lv['median_us']:10.1f} {lv['p99_us']:10.1f}")
    if result["core"]:
        c = result["core"]
        print(f"  {'C++ tick alone':18s} {c['median_us']:10.1f} {c['p99_us']:10.1f}")
    print(
        f"  {'tick (from Python)':18s} {result['tick_median_us']:10.1f} "
        f"{result['tick_p99_us']:10.1f}"
    )
    print(
        f"  {'glue':18s} {result['glue_median_us']:10.1f} {'':>10s}"
        "   (median update − median tick: ports, references, state)"
    )
    print(
        f"  {'  reading inputs':18s} {result['inputs']['median_us']:10.1f} "
        f"{result['inputs']['p99_us']:10.1f}   (the systems upstream evaluated in them)"
    )
    print(
        f"  {'LeafSystem update':18s} {result['update_median_us']:10.1f} "
        f"{result['update_p99_us']:10.1f}"
    )
    print(
        f"  isolated (inputs fixed, {iso['n']} updates): update {iso['update_median_us']:.1f}, "
        f"tick {iso['tick_median_us']:.1f}, glue {iso['glue_median_us']:.1f} µs median"
    )
    print("  solve paths: " + ", ".join(f"{k} ×{v}" for k, v in sorted(paths.items())))
    print(
        f"  tick_median_us={result['tick_median_us']:.1f} "
        f"tick_p99_us={result['tick_p99_us']:.1f} "
        f"update_median_us={result['update_median_us']:.1f} "
        f"glue_median_us={result['glue_median_us']:.1f}"
    )
    return result


def _isolated_update(controller, root_context, step, backend: str, n: int = 300) -> dict:
    """The LeafSystem update alone: the controller's state and inputs of the run's last instant
    copied into a context of its own (inputs fixed: nothing upstream to evaluate), `n` updates
    (`EvalUniquePeriodicDiscreteUpdate`) against `n` ticks of the same inputs in the same run."""

    sub = controller.GetMyContextFromRoot(root_context)
    ctx = controller.CreateDefaultContext()
    ctx.SetTimeStateAndParametersFrom(sub)
    for k in range(controller.num_input_ports()):
        port = controller.get_input_port(k)
        if port.HasValue(sub):
            port.FixValue(ctx, port.Eval(sub).copy())
    t = ctx.get_time()
    memory = controller.memory(ctx).copy()
    x = controller.get_input_port(0).Eval(ctx)
    q, u = x[: controller.model.nq], x[controller.model.nq :]
    hold = controller.hold_references(ctx).port_vectors()
    refs = np.concatenate(
        [
            controller.GetInputPort(name).Eval(ctx)
            if controller.GetInputPort(name).HasValue(ctx)
            else hold[name]
            for name in _port_sizes()
        ]
    )
    if backend != "native":
        refs = unpack(np.concatenate(((1.0,), refs)))
    updates, ticks = [], []
    for k in range(n):
        ctx.SetTime(t + (k % 2) * 1e-9)  # (a new time: the cached update is computed again)
        t0 = time.perf_counter()
        controller.EvalUniquePeriodicDiscreteUpdate(ctx)
        t1 = time.perf_counter()
        step(q, u, refs, None, t, memory)
        t2 = time.perf_counter()
        updates.append(t1 - t0)
        ticks.append(t2 - t1)
    up, tk = float(np.median(updates)) * 1e6, float(np.median(ticks)) * 1e6
    return {"n": n, "update_median_us": up, "tick_median_us": tk, "glue_median_us": up - tk}


def _port_sizes() -> dict:

    return PORT_SIZES
