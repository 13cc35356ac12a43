"""The planner runtime's per-update copy against run length (the soak's finding, measured alone).

    python -m alma.bench.runtime_copy [--minutes 0 1 5 10]

Runs `trot` for 1.5 s, takes the `LocomotionPlanner`'s runtime (`LocomotionCore`, Context
abstract state, deep-copied twice per 400 Hz update), gives a copy of it the COM-solve log of a
run of each length (50 Hz re-plans) and times `copy.deepcopy` of it. A benchmark: it prints.
"""

from __future__ import annotations

import argparse
import copy
import time

from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from alma.diagram import build
from alma.scenario import load_scenario


def copy_cost_us(minutes=(0.0, 1.0, 5.0, 10.0), n: int = 200) -> dict:

    scenario = load_scenario("trot")
    built = build(scenario)
    simulator = Simulator(built.diagram)
    ApplySimulatorConfig(scenario.simulator, simulator)
    simulator.Initialize()
    simulator.AdvanceTo(1.5)
    core = built.references.runtime(simulator.get_context())
    out = {}
    for m in minutes:
        run = copy.deepcopy(core)
        for _ in range(int(m * 60 * 50)):
            run.diag.com_solve_times.append(0.002)
        t0 = time.perf_counter()
        for _ in range(n):
            copy.deepcopy(run)
        out[m] = (time.perf_counter() - t0) / n * 1e6
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, nargs="+", default=[0.0, 1.0, 5.0, 10.0])
    args = ap.parse_args(argv)
    cost = copy_cost_us(tuple(args.minutes))
    print(
        "deepcopy(LocomotionCore) after a run of: "
        + "; ".join(f"{m:g} min {us:.0f} µs" for m, us in cost.items())
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
