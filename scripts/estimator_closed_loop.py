"""Shipped scenarios closed loop with the state estimator in the loop (issue 15): the README's
state-estimation table.

    python scripts/estimator_closed_loop.py OUT_DIR SCENARIO [SCENARIO ...] [--sink-rate R]
                                            [--compliance C] [--settling-time T] [--duration S]
                                            [--plot]

Each scenario runs with `estimation: !Filter {}` (the default; the options override its ground
model: `ground_sink_rate`, `ground_compliance`, `ground_settling_time`; everything else as
shipped); its metrics go to OUT_DIR/SCENARIO.json and the `estimator_*` figures are printed
(against the true state). `--plot` also draws OUT_DIR/SCENARIO_estimate.png: the estimated
against the true base velocity and position, and the height error, over the closed-loop run
(the README's figure: `... docs/experiments trot --duration 20 --plot`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from types import SimpleNamespace

from alma.estimation.estimation_config import Filter
from alma.run import RunOptions, run
from alma.scenario import load_scenario

KEYS = (
    "estimator_velocity_rms_error_mps",
    "estimator_attitude_rms_error_deg",
    "estimator_height_rms_error_m",
    "estimator_drift_per_m",
    "estimator_yaw_drift_deg",
)


def _plot(result, name: str, path: Path, metrics: dict) -> None:
    from experiments.estimator_replay import plot

    ctx = result.simulator.get_context()
    true_log = result.built.true_state_log.FindLog(ctx)
    est = result.built.state_log.FindLog(ctx)
    n = min(true_log.num_samples(), est.num_samples())
    rec = SimpleNamespace(t=true_log.sample_times()[:n], true_state=true_log.data()[:, :n].T)
    what = f"`{name}`, {rec.t[-1]:.0f} s closed loop"
    print("  plot", plot(rec, est.data()[:, :n].T, path, metrics, what), flush=True)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("scenarios", nargs="+")
    f = Filter()
    ap.add_argument("--sink-rate", type=float, default=f.ground_sink_rate)
    ap.add_argument("--compliance", type=float, default=f.ground_compliance)
    ap.add_argument("--settling-time", type=float, default=f.ground_settling_time)
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--plot", action="store_true", help="draw OUT/SCENARIO_estimate.png")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for name in args.scenarios:
        s = load_scenario(name)
        s.estimation = Filter(
            ground_sink_rate=args.sink_rate,
            ground_compliance=args.compliance,
            ground_settling_time=args.settling_time,
        )
        result = run(s, RunOptions(duration=args.duration))
        m = result.metrics
        (args.out / f"{name}.json").write_text(json.dumps(m, indent=1, default=str) + "\n")
        if args.plot:
            _plot(result, name, args.out / f"{name}_estimate.png", m)
        print(
            name,
            "fell" if m["fell"] else "ok",
            " ".join(f"{k}={m[k]:.4g}" for k in KEYS),
            flush=True,
        )


if __name__ == "__main__":
    main()
