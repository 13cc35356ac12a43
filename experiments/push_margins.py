"""Push-recovery margins: the largest impulse on the base the trotting robot survives, per push
direction and gait phase, found by bisection on the push force (fixed duration).

    python -m experiments.push_margins [--phases 0 0.25 0.5 0.75] [--directions front side diagonal]
                                       [--duration 0.1] [--tol 1.0] [--json out/push_margins.json]

Each trial is the shipped `push_recovery` scenario (trot in place, planner + WBC) with its pushes
replaced by one push of `duration` seconds on the base, starting at the given phase of the trot
cycle (cycle origin: the trot's start), followed by `--settle` seconds. A trial is survived if the
run neither falls (`fell`: base below the scenario's height fraction or tilted beyond its bound,
or NaN) nor needs the WBC's fallback. Directions are where the push comes *from* (the robot faces
+x): front = force along -x, side = from the right, along +y, diagonal = from the front-right.
The bisection keeps [survived, fell] brackets on the impulse; it first doubles the upper end
until a trial falls (up to `--max-impulse`). Prints a table and writes the brackets and every
trial as JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from alma.planning.config import resolve_gait_parameters
from alma.planning.gait import DEFAULT_GAIT_PARAMETERS
from alma.run import RunOptions, run
from alma.scenario import load_scenario
from alma.station.disturbances import Push

DIRECTIONS = {  # unit force direction (world frame) of a push coming from ...
    "front": (-1.0, 0.0, 0.0),
    "side": (0.0, 1.0, 0.0),
    "diagonal": (-math.sqrt(0.5), math.sqrt(0.5), 0.0),
}
WARMUP_CYCLES = 3  # trot cycles before the push


def trial(direction: str, phase: float, impulse: float, duration: float, settle: float) -> dict:
    """One push of `impulse` N s over `duration` s at `phase` of the trot cycle."""
    scenario = load_scenario("push_recovery")
    loco = scenario.locomotion
    gait = loco.gait
    params = resolve_gait_parameters(loco, gait)
    cycle = params.cycle_time or DEFAULT_GAIT_PARAMETERS[gait][0]
    t_push = params.lead_in + (WARMUP_CYCLES + phase) * cycle
    force = (impulse / duration) * np.asarray(DIRECTIONS[direction])
    scenario.pushes = [Push(t=t_push, duration=duration, force=[float(f) for f in force])]
    scenario.duration = t_push + duration + settle
    start = time.perf_counter()
    m = run(scenario, RunOptions()).metrics
    survived = (not m["fell"]) and m["fallback_ticks"] == 0 and m["nan_count"] == 0
    return {
        "direction": direction,
        "phase": phase,
        "impulse_Ns": impulse,
        "force_N": float(np.linalg.norm(force)),
        "t_push": t_push,
        "survived": bool(survived),
        "fell": bool(m["fell"]),
        "fallback_ticks": m["fallback_ticks"],
        "max_roll_rad": m["max_roll_rad"],
        "max_pitch_rad": m["max_pitch_rad"],
        "early_touchdowns": m["early_touchdowns"],
        "wall_s": time.perf_counter() - start,
    }


def margin(direction: str, phase: float, args, log) -> dict:
    """Bisection bracket [largest survived, smallest fallen] impulse for one direction/phase."""
    lo, hi = 0.0, None
    x = args.start_impulse
    while hi is None:  # grow until a push is not survived
        r = trial(direction, phase, x, args.duration, args.settle)
        log(r)
        if r["survived"]:
            lo = x
            if x >= args.max_impulse:
                break
            x = min(2.0 * x, args.max_impulse)
        else:
            hi = x
    while hi is not None and hi - lo > args.tol:
        x = 0.5 * (lo + hi)
        r = trial(direction, phase, x, args.duration, args.settle)
        log(r)
        if r["survived"]:
            lo = x
        else:
            hi = x
    return {"direction": direction, "phase": phase, "survived_Ns": lo, "fell_Ns": hi}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--directions", nargs="+", default=list(DIRECTIONS), choices=list(DIRECTIONS))
    p.add_argument(
        "--phases",
        nargs="+",
        type=float,
        default=[0.0, 0.25, 0.5, 0.75],
        help="gait phases of the push start, in [0, 1) of the trot cycle",
    )
    p.add_argument("--duration", type=float, default=0.1, help="push duration [s]")
    p.add_argument("--settle", type=float, default=2.5, help="simulated time after the push [s]")
    p.add_argument("--start-impulse", type=float, default=20.0, help="first impulse tried [N s]")
    p.add_argument("--max-impulse", type=float, default=160.0, help="largest impulse tried [N s]")
    p.add_argument(
        "--tol", type=float, default=2.0, help="bisection stops at this bracket width [N s]"
    )
    p.add_argument("--json", default="out/push_margins.json", help="where to write the results")
    args = p.parse_args(argv)
    if not all(0.0 <= ph < 1.0 for ph in args.phases) or args.duration <= 0 or args.tol <= 0:
        p.error("phases must be in [0, 1), duration and tol > 0")
    trials: list[dict] = []

    def log(r):
        trials.append(r)
        print(
            f"  {r['direction']:8s} phase {r['phase']:.2f}  {r['impulse_Ns']:7.2f} N s "
            f"({r['force_N']:6.1f} N)  {'survived' if r['survived'] else 'FELL'}  [{r['wall_s']:.0f} s]",
            flush=True,
        )

    results = [margin(d, ph, args, log) for d in args.directions for ph in args.phases]
    print(
        f"\nlargest impulse survived (push of {args.duration} s on the base, trot in place), N s:"
    )
    print("direction  " + "".join(f"  phase {ph:<5.2f}" for ph in args.phases))
    for d in args.directions:
        row = [r for r in results if r["direction"] == d]
        cells = []
        for r in row:
            hi = "none" if r["fell_Ns"] is None else f"{r['fell_Ns']:.1f}"
            cells.append(f"  {r['survived_Ns']:5.1f}-{hi:<5s}")
        print(f"{d:9s}  " + "".join(cells))
    print("(survived-fell bracket; 'none': survived up to --max-impulse)")
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps(
            {
                "push_duration_s": args.duration,
                "settle_s": args.settle,
                "tolerance_Ns": args.tol,
                "margins": results,
                "trials": trials,
            },
            indent=2,
        )
        + "\n"
    )
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
