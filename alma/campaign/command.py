"""`alma campaign`: randomized trials over shipped scenarios, on local cores or Ray."""

from __future__ import annotations

import sys
import time
from pathlib import Path

DEFAULT_SCENARIOS = ("trot", "fixed_gripper_trot", "payload_human", "door")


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
    s.add_argument("--envelope", metavar="YAML", help="ranges of the randomization (an Envelope)")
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
    from alma.campaign.trials import Envelope

    if path is None:
        return Envelope()
    from pydrake.common.yaml import yaml_load_typed

    return yaml_load_typed(schema=Envelope, filename=str(path))


def cmd_campaign(args) -> int:
    from alma.bench import machine
    from alma.campaign.report import write_report
    from alma.campaign.trials import draw_trial, draw_trials
    from alma.scenario import shipped_scenarios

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
        from alma.campaign.apply import trial_scenario
        from alma.run import RunOptions, run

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
    from tqdm import tqdm

    bar = tqdm(total=len(trials), unit="trial", file=sys.stderr, dynamic_ncols=True)
    failures = [0]

    def progress(r):
        failures[0] += not r.success
        bar.set_postfix(failed=failures[0])
        bar.update(1)

    t0 = time.perf_counter()
    if args.ray is not None:
        from alma.campaign.runner import run_ray

        results = run_ray(trials, args.duration, args.ray, progress)
        backend = f"Ray ({args.ray})"
    else:
        from alma.campaign.runner import run_local

        results = run_local(trials, args.duration, args.workers, progress)
        backend = f"local pool ({args.workers or 'all'} workers)"
    bar.close()
    meta = {
        "seed": args.seed,
        "scenarios": names,
        "only": args.only,
        "duration": args.duration,
        "backend": backend,
        "machine": machine(),
        "wall_s": time.perf_counter() - t0,
    }
    summary = write_report(out, results, env, meta)
    s = summary["all"]
    print(
        f"{s['successes']}/{s['trials']} trials succeeded; nominal envelope: "
        f"{summary['nominal']['successes']}/{summary['nominal']['trials']}; report {out / 'campaign.md'}"
    )
    return 0
