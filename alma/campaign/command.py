"""`alma campaign`: randomized trials over shipped scenarios, on local cores or Ray."""

from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict
from pathlib import Path

from pydrake.common.yaml import yaml_load_typed
from tqdm import tqdm

from alma.bench.loop import machine
from alma.campaign.apply import trial_scenario
from alma.campaign.report import write_report
from alma.campaign.runner import TrialResult, run_local, run_ray
from alma.campaign.trials import Envelope, draw_trial, draw_trials
from alma.run import RunOptions, run
from alma.scenario import shipped_scenarios

DEFAULT_SCENARIOS = ("trot", "fixed_gripper_trot", "payload_human", "door")
ENVELOPE_YAML = Path(__file__).with_name("envelope.yaml")  # the default Envelope, spelled out


def add_command(sub) -> None:
    s = sub.add_parser(
        "campaign",
        help="randomized robustness trials (friction, payload, pushes, noise, "
        "latency, model errors) with a report",
    )
    s.add_argument(
        "--scenarios",
        nargs="+",
        default=None,
        help=f"shipped scenarios (default: those of {', '.join(DEFAULT_SCENARIOS)} that exist)",
    )
    s.add_argument("--trials", type=int, default=200)
    s.add_argument(
        "--seed", type=int, default=0, help="campaign seed: trial i is drawn from (seed, i)"
    )
    s.add_argument(
        "--duration",
        type=float,
        default=None,
        help="simulated seconds per trial (default: the scenario's)",
    )
    s.add_argument(
        "--workers", type=int, default=None, help="local worker processes (default: all cores)"
    )
    s.add_argument(
        "--ray",
        nargs="?",
        const="local",
        default=None,
        metavar="ADDRESS",
        help="run the trials on Ray: a cluster address, or no value for a local instance",
    )
    s.add_argument(
        "--envelope",
        metavar="YAML",
        help="ranges of the randomization and the nominal envelope (an Envelope; default "
        "alma/campaign/envelope.yaml)",
    )
    s.add_argument(
        "--resume",
        action="store_true",
        help="keep the trials already in OUT/trials.jsonl (the same draws) and run the rest",
    )
    s.add_argument(
        "--report-only",
        action="store_true",
        help="write the report from OUT/trials.jsonl as it is (a partial run), running nothing",
    )
    s.add_argument(
        "--trial", type=int, default=None, help="re-run only this trial of the seed (with a replay)"
    )
    s.add_argument(
        "--only",
        nargs="+",
        default=None,
        metavar="SCENARIO",
        help="of the campaign's trials, run only those of these scenarios (the same draws)",
    )
    s.add_argument("--out", default="out/campaign", help="report folder")
    s.set_defaults(func=cmd_campaign)


def _envelope(path):
    return yaml_load_typed(schema=Envelope, filename=str(path or ENVELOPE_YAML))


def _done(jsonl: Path, trials) -> dict[int, TrialResult]:
    """The results in `jsonl` of these very trials (same index and draws), by index."""
    by_index = {t.index: t.to_dict() for t in trials}
    done = {}
    if jsonl.exists():
        for line in jsonl.read_text().splitlines():
            rec = json.loads(line) if line.strip() else None
            if rec and by_index.get(rec["trial"]["index"]) == rec["trial"]:
                done[rec["trial"]["index"]] = TrialResult(**rec)
    return done


def cmd_campaign(args) -> int:
    shipped = set(shipped_scenarios())
    names = args.scenarios or [n for n in DEFAULT_SCENARIOS if n in shipped]
    unknown = [n for n in names if n not in shipped]
    if unknown or not names:
        print(f"alma campaign: unknown scenario(s) {unknown or names}", file=sys.stderr)
        return 2
    if args.trials < 1:
        print("alma campaign: --trials must be >= 1", file=sys.stderr)
        return 2
    env = _envelope(args.envelope)
    out = Path(args.out)
    if (
        args.trial is not None
    ):  # one trial again, with its replay: the worst trials are replayable by seed
        trial = draw_trial(args.seed, args.trial, names, env)
        scenario = trial_scenario(trial, args.duration)
        out.mkdir(parents=True, exist_ok=True)
        result = run(
            scenario,
            RunOptions(
                record=out / f"trial{args.trial}.html", metrics=out / f"trial{args.trial}.json"
            ),
        )
        print(
            f"trial {args.trial} ({trial.scenario}): fell={result.metrics.get('fell')}; "
            f"replay {out / f'trial{args.trial}.html'}"
        )
        return 0
    trials = draw_trials(args.seed, args.trials, names, env)
    if args.only:
        stray = sorted(set(args.only) - set(names))
        if stray:
            print(
                f"alma campaign: --only {stray} not among the campaign's scenarios {names}",
                file=sys.stderr,
            )
            return 2
        trials = [t for t in trials if t.scenario in args.only]

    out.mkdir(parents=True, exist_ok=True)
    jsonl = out / "trials.jsonl"  # every result as it comes: a stopped run keeps its trials
    done = _done(jsonl, trials) if (args.resume or args.report_only) else {}
    if not done:
        jsonl.write_text("")
    planned = trials
    trials = [] if args.report_only else [t for t in trials if t.index not in done]
    bar = tqdm(total=len(trials), unit="trial", file=sys.stderr, dynamic_ncols=True)
    failures = [0]

    def progress(r):
        failures[0] += not r.success
        with jsonl.open("a") as f:
            f.write(json.dumps(asdict(r)) + "\n")
        bar.set_postfix(failed=failures[0])
        bar.update(1)

    t0 = time.perf_counter()
    if not trials:
        results, backend = [], "(from trials.jsonl)"
    elif args.ray is not None:
        results = run_ray(trials, args.duration, args.ray, progress)
        backend = f"Ray ({args.ray})"
    else:
        results = run_local(trials, args.duration, args.workers, progress)
        backend = f"local pool ({args.workers or 'all'} workers)"
    bar.close()
    new = {r.trial["index"]: r for r in results}
    results = [done.get(t.index) or new.get(t.index) for t in planned]
    results = [r for r in results if r is not None]
    meta = {
        "seed": args.seed,
        "scenarios": names,
        "only": args.only,
        "duration": args.duration,
        "backend": backend,
        "machine": machine(),
        "wall_s": time.perf_counter() - t0,
        "planned_trials": len(planned),
        "envelope": str(args.envelope or "alma/campaign/envelope.yaml"),
    }
    summary = write_report(out, results, env, meta)
    s = summary["all"]
    print(
        f"{s['successes']}/{s['trials']} trials succeeded; nominal envelope: "
        f"{summary['nominal']['successes']}/{summary['nominal']['trials']}; report {out / 'campaign.md'}"
    )
    return 0
