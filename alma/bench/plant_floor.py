"""The plant's own cost, the floor of every real-time factor: the passive `stand` robot (zero
torques) under the shipped plant settings and alternatives, interleaved in one run.

    python -m alma.bench.plant_floor [--duration 2] [--rounds 2]

Prints the real-time factor of each setting per round and the robot's collision geometry count.
A benchmark: it changes no scenario and asserts nothing (the alternatives change the physics:
a shipped scenario would have to re-establish its asserted numbers under any of them).
"""

from __future__ import annotations

import argparse
import time

from pydrake.multibody.tree import BodyIndex
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from alma.diagram import build
from alma.scenario import PassiveController, load_scenario

CASES = {
    "as shipped (1 ms, SAP)": {},
    "2 ms step": {"time_step": 0.002},
    "similar approximation": {"discrete_contact_approximation": "similar"},
    "lagged approximation": {"discrete_contact_approximation": "lagged"},
}


def passive_rtf(plant_settings: dict, duration: float) -> tuple[float, int]:

    scenario = load_scenario("stand")
    scenario.controller = PassiveController()
    for key, value in plant_settings.items():
        setattr(scenario.plant, key, value)
    built = build(scenario)
    plant = built.station.plant
    geometries = sum(
        len(plant.GetCollisionGeometriesForBody(plant.get_body(BodyIndex(i))))
        for i in range(plant.num_bodies())
    )
    simulator = Simulator(built.diagram)
    ApplySimulatorConfig(scenario.simulator, simulator)
    simulator.Initialize()
    t0 = time.perf_counter()
    simulator.AdvanceTo(duration)
    return duration / (time.perf_counter() - t0), geometries


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args(argv)
    rtfs = {name: [] for name in CASES}
    geometries = 0
    for _ in range(args.rounds):
        for name, settings in CASES.items():
            rtf, geometries = passive_rtf(settings, args.duration)
            rtfs[name].append(rtf)
    for name, values in rtfs.items():
        print(f"  {name:28s} real-time factor {', '.join(f'{v:.2f}' for v in values)}")
    print(f"  collision geometries (robot and ground): {geometries}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
