#!/usr/bin/env python
"""Record, and compare, the state trajectories of shipped scenarios: the check that a refactor
(or a second controller backend) changes nothing.

    python scripts/state_snapshot.py record OUT [--scenarios trot door ...] [--duration S] [--workers N]
    python scripts/state_snapshot.py compare A B [--tol 1e-9]

`record` runs each scenario (full length unless --duration) and writes OUT/NAME.npz with the
logged estimated state, the simulated true state (when sensing is noisy) and the commanded
torques, and OUT/NAME.json with the run's metrics. `compare` prints, per scenario, whether the
logs are bit-identical, else the largest absolute difference per log, and exits 1 when one
exceeds --tol (or differs in shape). Metrics are compared key by key (numbers to --tol).
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np


def _record_one(name: str, out: str, duration: float | None) -> str:
    from alma.run import RunOptions, run
    from alma.scenario import load_scenario

    scenario = load_scenario(name)
    result = run(scenario, RunOptions(duration=duration))
    built, ctx = result.built, result.simulator.get_context()
    logs = {"state": built.state_log, "torque": built.torque_log}
    if built.true_state_log is not None:
        logs["true_state"] = built.true_state_log
    arrays = {}
    for key, sink in logs.items():
        log = sink.FindLog(ctx)
        arrays[f"{key}_t"] = log.sample_times()
        arrays[key] = log.data()
    path = Path(out)
    np.savez_compressed(path / f"{name}.npz", **arrays)
    metrics = {
        k: v for k, v in result.metrics.items() if k not in ("wall_time_s", "real_time_factor")
    }
    (path / f"{name}.json").write_text(
        json.dumps(metrics, indent=1, sort_keys=True, default=str) + "\n"
    )
    return name


def record(args) -> int:
    from alma.scenario import shipped_scenarios

    names = args.scenarios or list(shipped_scenarios())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for name in pool.map(
            _record_one, names, [str(out)] * len(names), [args.duration] * len(names)
        ):
            print(f"recorded {name}", flush=True)
    return 0


def _metric_diff(a, b, tol: float) -> str | None:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        if a == b or (np.isnan(a) and np.isnan(b)):
            return None
        return None if abs(a - b) <= tol else f"{a!r} vs {b!r}"
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        diffs = [d for d in (_metric_diff(x, y, tol) for x, y in zip(a, b)) if d]
        return diffs[0] if diffs else None
    return None if a == b else f"{a!r} vs {b!r}"


def compare(args) -> int:
    a, b = Path(args.a), Path(args.b)
    bad = 0
    for fa in sorted(a.glob("*.npz")):
        fb = b / fa.name
        if not fb.exists():
            print(f"{fa.stem:24s} missing in {b}")
            bad += 1
            continue
        za, zb = np.load(fa), np.load(fb)
        parts, worst = [], 0.0
        for key in sorted(set(za.files) | set(zb.files)):
            if key not in za.files or key not in zb.files or za[key].shape != zb[key].shape:
                parts.append(f"{key}: shape/missing")
                worst = np.inf
                continue
            if np.array_equal(za[key], zb[key], equal_nan=True):
                continue
            d = float(np.nanmax(np.abs(za[key] - zb[key])))
            worst = max(worst, d)
            parts.append(f"{key}: max |Δ| {d:.3g}")
        ma = (
            json.loads((a / f"{fa.stem}.json").read_text())
            if (a / f"{fa.stem}.json").exists()
            else {}
        )
        mb = (
            json.loads((b / f"{fa.stem}.json").read_text())
            if (b / f"{fa.stem}.json").exists()
            else {}
        )
        changed = {k: _metric_diff(ma.get(k), mb.get(k), args.tol) for k in set(ma) & set(mb)}
        changed = {k: v for k, v in changed.items() if v}
        only = sorted(set(ma) ^ set(mb))
        verdict = (
            "bit-identical" if not parts else ("within tol" if worst <= args.tol else "DIFFERS")
        )
        bad += verdict == "DIFFERS"
        print(f"{fa.stem:24s} {verdict:13s} {'; '.join(parts)}")
        for k, v in sorted(changed.items()):
            print(f"{'':24s}   metric {k}: {v}")
        if only:
            print(f"{'':24s}   metrics in one only: {', '.join(only)}")
    return 1 if bad else 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("out")
    r.add_argument("--scenarios", nargs="*")
    r.add_argument("--duration", type=float)
    r.add_argument("--workers", type=int, default=2)
    c = sub.add_parser("compare")
    c.add_argument("a")
    c.add_argument("b")
    c.add_argument("--tol", type=float, default=1e-9)
    args = p.parse_args(argv)
    return record(args) if args.cmd == "record" else compare(args)


if __name__ == "__main__":
    sys.exit(main())
