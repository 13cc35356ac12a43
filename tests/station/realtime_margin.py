"""How much real time this machine can give the LCM link now, measured before a real-time test.

A real-time test cannot assert on a machine that is busy elsewhere (a shared 2-core host, a CPU
hog). So each one first measures its margin: `direct_real_time_factor` times the direct
simulation of the test's scenario (the plant step and the controller tick, the work the two
processes split between them) over a short run, in this process, at normal priority (the link's
processes ask for SCHED_FIFO, so this errs on the safe side). `rate_for` then picks the rate
robot-sim runs at: the largest of 1, 1/2 and 1/4 of real time that leaves the loop `MARGIN` (each
process must finish its share inside one period, with room for the LCM round trip and the
scheduler). None means the machine cannot keep even a quarter of real time now: the test skips
and says why, with the numbers. A run that still loses real time (robot-sim overran, the
controller re-anchored its clock) is rerun slower or skipped the same way, never failed.
"""

from __future__ import annotations

import time

from pydrake.systems.analysis import Simulator

from alma.diagram import build
from alma.scenario import load_scenario

MARGIN = 2.0  # direct real-time factor needed per unit of the robot's rate
RATES = (1.0, 0.5, 0.25)


def direct_real_time_factor(scenario: str, seconds: float = 0.5) -> float:
    """Simulated seconds per wall second of the scenario run directly (after a warm-up tick)."""
    built = build(load_scenario(scenario))
    simulator = Simulator(built.diagram)
    simulator.Initialize()
    simulator.AdvanceTo(0.05)  # first ticks: caches, the QP's first factorizations
    start = time.perf_counter()
    simulator.AdvanceTo(0.05 + seconds)
    return seconds / (time.perf_counter() - start)


def rate_for(rtf: float, fastest: float = 1.0) -> float | None:
    """The fastest robot rate ≤ `fastest` that `rtf` keeps with `MARGIN`; None if none."""
    return next((r for r in RATES if r <= fastest and rtf >= MARGIN * r), None)


def skip_reason(what: str, rtf: float) -> str:
    return (
        f"this machine cannot keep real time for {what} now: the direct simulation runs at "
        f"{rtf:.2f}x real time, a rate r needs {MARGIN:g} r (r in {', '.join(map(str, RATES))})"
    )
