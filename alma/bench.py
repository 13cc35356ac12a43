"""Benchmarks print numbers; they never pass or fail. (`alma bench ...`)"""

from __future__ import annotations

import platform
import statistics
import time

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
    print(f"  plant dt {scenario.plant.time_step * 1e3:.1f} ms, controller {scenario.controller.rate_hz:.0f} Hz")
    print(f"  real-time factor: median {result['real_time_factor_median']:.2f} "
          f"(runs: {', '.join(f'{r:.2f}' for r in rtfs)}), build {result['build_s_median']:.2f} s")
    return result
