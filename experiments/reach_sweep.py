"""Reach in every direction (issue 17, Figs. 3/8): ground targets at 8 azimuths around the robot,
each reached in the three runs of `reach_torso_adaptation` (with the adaptation task, without it:
Table I's controller, and without it with a soft torso orientation task).

    python -m experiments.reach_sweep [--radius 1.10] [--height 0.05] [--azimuths 0 45 ...]
                                      [--workers 1] [--out out/reach_sweep] [--short]

A target lies on a circle of `--radius` around the base's nominal position, `--height` above the
ground, at azimuth θ from the robot's heading (0: front, 90: left); the gripper points down and
turns with θ. Its waypoints (offsets from the initial gripper pose, as in the shipped scenario)
move there in 3 s and hold 3 s; the distance is the mean gripper-to-target distance over the last
2 s. The default radius, 1.10 m (the shipped front target's), lies beyond what Table I's
controller reaches at every azimuth, so a gain shows (at 0.95 m Table I's controller misses the
front target by only 11 cm, which caps the gain there). metrics.json: per azimuth the three
distances, `reach_gain_m` (the
adaptation task's share: without − with), `soft_torso_gain_m` (without − soft torso) and whether
the target was reached with adaptation (within `REACHED_M`, without falling), and which
runs fell (a fallen run's distance is no reach); reach_sweep.png: the gains in polar
form. `--short`: the front and left targets, with and without adaptation.

`--bisect LO HI [--steps N]`: per azimuth, the farthest target reached with adaptation, by
bisection of the radius in [LO, HI] (`reach_radius`), and the gain at that radius (without −
with); where none is reached, why (a fall, or how far short). Every run is appended to
out/runs.jsonl as it ends; reach_sweep_bisection.png is the polar plot. `--short --bisect`: the
front azimuth, one halving. `--from-runs runs.jsonl` summarizes a (partial) sweep's runs again.
"""

from __future__ import annotations

import json
import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from alma.control.reference_plan import Waypoint
from alma.robot.model import load_robot_model
from alma.scenario import load_scenario
from experiments.common import experiment_main, save, write_metrics
from experiments.reach_torso_adaptation import RUNS, reach_run

NAME = "reach_sweep"
AZIMUTHS = (0, 45, 90, 135, 180, 225, 270, 315)  # deg from the heading, counter-clockwise
REACHED_M = 0.05  # a target "reachable with adaptation": held within this distance
MOVE_S, HOLD_S = 3.0, 3.0
PAPER = {"reach_gain_m": 0.15}


def initial_gripper_and_base() -> tuple[np.ndarray, np.ndarray]:
    """Gripper and base positions in W at the nominal pose (the offsets' origin)."""
    plant, _, m = load_robot_model()
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, m.q_nominal)
    p_G = plant.GetFrameByName(m.gripper_frame).CalcPoseInWorld(ctx).translation()
    p_B = plant.GetBodyByName(m.base_body).EvalPoseInWorld(ctx).translation()
    return p_G, p_B


def target_scenario(
    azimuth_deg: float, radius: float, height: float, base_scenario: str | None = None
):
    """The shipped reach scenario with one ground target at `azimuth_deg` (module docstring)."""
    s = load_scenario(base_scenario or "reach_torso_adaptation")
    p_G, p_B = initial_gripper_and_base()
    a = math.radians(azimuth_deg)
    target = np.array([p_B[0] + radius * math.cos(a), p_B[1] + radius * math.sin(a), height])
    offset = [float(x) for x in target - p_G]
    rpy = [0.0, 90.0, float(azimuth_deg)]
    s.references.gripper_waypoints = [
        Waypoint(0.0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
        Waypoint(MOVE_S, offset, rpy),
        Waypoint(MOVE_S + HOLD_S, offset, rpy),
    ]
    s.duration = MOVE_S + HOLD_S
    s.name = f"{NAME}_{azimuth_deg:g}"
    return s


def one_run(args) -> tuple[float, str, float, dict]:
    """(azimuth, run, mean distance over the hold, the run's metrics)."""
    azimuth, run, radius, height = args
    t, d, _, windows, metrics = reach_run(
        run, scenario=target_scenario(azimuth, radius, height), replay=""
    )
    lo, hi = windows[0]
    return azimuth, run, float(np.mean(d[(t >= lo) & (t <= hi)])), metrics


def sweep(azimuths, radius: float, height: float, runs=RUNS, workers: int = 1) -> dict:
    """Every (azimuth, run) simulated (no replays: `reach_torso_adaptation` has them)."""
    jobs = [(a, r, radius, height) for a in azimuths for r in runs]
    if workers > 1:
        with ProcessPoolExecutor(workers) as pool:
            results = list(pool.map(one_run, jobs))
    else:
        results = [one_run(j) for j in jobs]
    dist = {(a, r): d for a, r, d, _ in results}
    fell = {(a, r): bool(m["fell"]) for a, r, _, m in results}
    per = []
    for a in azimuths:
        row = {"azimuth_deg": a, **{f"distance_{r}_m": dist[a, r] for r in runs}}
        row["reach_gain_m"] = dist[a, "without_adaptation"] - dist[a, "with_adaptation"]
        if "soft_torso" in runs:
            row["soft_torso_gain_m"] = dist[a, "without_adaptation"] - dist[a, "soft_torso"]
        row["reached_with_adaptation"] = (
            dist[a, "with_adaptation"] <= REACHED_M and not fell[a, "with_adaptation"]
        )
        row["fell"] = [r for r in runs if fell[a, r]]  # a fallen run's distance is no reach
        per.append(row)
    metrics = {
        "radius_m": radius,
        "height_m": height,
        "targets": per,
        "fell": any(m["fell"] for *_, m in results),
        "fallback_ticks": sum(int(m.get("fallback_ticks", 0)) for *_, m in results),
        "clamp_ticks": sum(int(m.get("clamp_ticks", 0)) for *_, m in results),
    }
    reached = [row["reach_gain_m"] for row in per if row["reached_with_adaptation"]]
    metrics["min_reach_gain_reached_m"] = min(reached) if reached else None
    metrics["reach_gain_m"] = float(np.mean([row["reach_gain_m"] for row in per]))
    metrics["reach_gain_per_azimuth_m"] = [row["reach_gain_m"] for row in per]
    metrics["fell_per_azimuth"] = [bool(row["fell"]) for row in per]
    return metrics


def reached(distance: float, fell: bool) -> bool:
    """A target "reachable with adaptation": held within `REACHED_M`, without falling."""
    return distance <= REACHED_M and not fell


def measure_run(azimuth: float, run: str, radius: float, height: float) -> tuple[float, bool]:
    """(mean distance over the hold, fell) of one run at one target."""
    _, _, d, metrics = one_run((azimuth, run, radius, height))
    return d, bool(metrics["fell"])


def reach_radius(azimuth, lo, hi, steps, height, measure=measure_run, log=None) -> dict:
    """The farthest target reached with adaptation at `azimuth`, by bisection of the radius in
    [lo, hi] (`steps` halvings; `lo` is tried only when no midpoint is reached), and the gain
    there: the distance without adaptation − with it, at that radius. `measure(azimuth, run,
    radius, height)` -> (distance, fell); `log(row)` is told every run (a partial sweep)."""
    tried = []

    def run(name, r):
        d, fell = measure(azimuth, name, r, height)
        tried.append({"run": name, "radius_m": r, "distance_m": d, "fell": fell})
        if log is not None:
            log({"azimuth_deg": azimuth, **tried[-1]})
        return d, fell

    best = None  # the farthest radius reached
    a, b = lo, hi
    for _ in range(steps):
        mid = 0.5 * (a + b)
        if reached(*run("with_adaptation", mid)):
            best, a = mid, mid
        else:
            b = mid
    if best is None and reached(*run("with_adaptation", lo)):
        best = lo
    if best is not None:
        run("without_adaptation", best)
    return summarize(azimuth, tried, height)


def arm_geometry():
    """The shoulder pivot S in W at the nominal pose and the arm (`reach_governor.arm_reach`:
    the wrist centre in G, the stretched length L = |S J3| + |J3 W|)."""
    from alma.planning.reach_governor import arm_reach

    plant, _, m = load_robot_model()
    arm = arm_reach(plant, m)
    _, p_B = initial_gripper_and_base()
    return p_B + arm.s_B, arm


def wrist_to_shoulder(azimuth: float, radius: float, height: float) -> float:
    """|S W| for the target's pose (the gripper pointing down, turned with the azimuth, as
    `target_scenario` has it), S at the nominal pose: beyond L the arm cannot hold it there."""
    from pydrake.math import RollPitchYaw

    S, arm = arm_geometry()
    _, p_B = initial_gripper_and_base()
    a = math.radians(azimuth)
    target = np.array([p_B[0] + radius * math.cos(a), p_B[1] + radius * math.sin(a), height])
    R = RollPitchYaw(0.0, math.pi / 2, a).ToRotationMatrix().matrix()
    return float(np.linalg.norm(target + R @ arm.w_G - S))


def summarize(azimuth, tried: list[dict], height: float) -> dict:
    """An azimuth's row from its runs (`reach_radius`'s, or a partial sweep's runs.jsonl): the
    farthest radius reached with adaptation and the gain there, else why none was."""
    row = {"azimuth_deg": azimuth, "runs": tried, "reach_radius_m": None, "reach_gain_m": None}
    ok = [r for r in tried if r["run"] == "with_adaptation" and reached(r["distance_m"], r["fell"])]
    if ok:
        best = max(ok, key=lambda r: r["radius_m"])
        row.update(reach_radius_m=best["radius_m"], distance_with_adaptation_m=best["distance_m"])
        without = [
            r
            for r in tried
            if r["run"] == "without_adaptation" and r["radius_m"] == best["radius_m"]
        ]
        if without:
            row.update(
                distance_without_adaptation_m=without[0]["distance_m"],
                without_fell=without[0]["fell"],
                reach_gain_m=without[0]["distance_m"] - best["distance_m"],
            )
        return row
    runs = [r for r in tried if r["run"] == "with_adaptation"]
    if not runs:
        return row
    near = min(runs, key=lambda r: r["radius_m"])
    r = near["radius_m"]
    row["wrist_to_shoulder_m"] = wrist_to_shoulder(azimuth, r, height)
    row["arm_stretched_m"] = arm_geometry()[1].reach
    short = "the robot fell" if near["fell"] else f"{100 * near['distance_m']:.0f} cm short"
    row["why_not"] = (
        f"not reached at {r:g} m: {short}; the wrist centre would be "
        f"{row['wrist_to_shoulder_m']:.2f} m from the shoulder, the stretched arm "
        f"{row['arm_stretched_m']:.2f} m"
    )
    return row


def sweep_from_runs(path: Path, height: float) -> list[dict]:
    """The rows of a (partial) bisection sweep from its runs.jsonl, azimuths in order of first
    appearance."""
    runs: dict[float, list] = {}
    for line in path.read_text().splitlines():
        r = json.loads(line)
        runs.setdefault(r.pop("azimuth_deg"), []).append(r)
    return [summarize(a, tried, height) for a, tried in runs.items()]


def bisection_sweep(azimuths, lo, hi, steps, height, out: Path, workers: int = 1) -> dict:
    """`reach_radius` at every azimuth (each run appended to out/runs.jsonl as it ends)."""
    out.mkdir(parents=True, exist_ok=True)
    runs_log = out / "runs.jsonl"

    def log(row):
        with runs_log.open("a") as f:
            f.write(json.dumps(row) + "\n")

    args = [(a, lo, hi, steps, height) for a in azimuths]
    if workers > 1:
        with ProcessPoolExecutor(workers) as pool:
            rows = list(pool.map(_reach_radius_job, args))
        for row in rows:
            for r in row["runs"]:
                log({"azimuth_deg": row["azimuth_deg"], **r})
    else:
        rows = [reach_radius(*a, log=log) for a in args]
    return bisection_metrics(rows, lo, hi, steps, height)


def bisection_metrics(rows: list[dict], lo, hi, steps, height) -> dict:
    gains = [r["reach_gain_m"] for r in rows if r["reach_gain_m"] is not None]
    return {
        "radius_range_m": [lo, hi],
        "bisection_steps": steps,
        "height_m": height,
        "azimuths": rows,
        "min_reach_gain_reached_m": min(gains) if gains else None,
        "reach_radius_per_azimuth_m": [r["reach_radius_m"] for r in rows],
        "reach_gain_per_azimuth_m": [r["reach_gain_m"] for r in rows],
    }


def _reach_radius_job(args) -> dict:
    return reach_radius(*args)


def plot_bisection(metrics: dict, path: Path) -> Path:
    """Polar: the reach radius and the gain there per azimuth; unreached azimuths say why."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = metrics["azimuths"]
    fig = plt.figure(figsize=(6.5, 6.5))
    ax = fig.add_subplot(projection="polar")
    ok = [r for r in rows if r["reach_gain_m"] is not None]
    if ok:
        th = np.radians([r["azimuth_deg"] for r in ok])
        ax.plot(th, [100 * r["reach_radius_m"] for r in ok], "ko", label="reach radius [cm]")
        ax.plot(th, [100 * r["reach_gain_m"] for r in ok], "bs", label="gain there [cm]")
        for r in ok:
            ax.annotate(
                f"+{100 * r['reach_gain_m']:.0f}",
                (math.radians(r["azimuth_deg"]), 100 * r["reach_gain_m"]),
                fontsize=7,
                color="tab:blue",
            )
    for r in rows:
        if r["reach_gain_m"] is None:
            note = "not reached"
            if "wrist_to_shoulder_m" in r:
                note += (
                    f"\n|SW| {r['wrist_to_shoulder_m']:.2f} m\n(arm {r['arm_stretched_m']:.2f} m)"
                )
            where = (math.radians(r["azimuth_deg"]), 45)
            ax.annotate(note, where, fontsize=7, color="tab:red", ha="center", va="center")
    lo, hi = metrics["radius_range_m"]
    ax.set_title(
        f"Farthest ground target reached with adaptation (bisection in [{lo:g}, {hi:g}] m)\n"
        "and the adaptation's gain there [cm]; paper: +15 cm",
        fontsize=9,
    )
    ax.legend(fontsize=7, loc="lower left", bbox_to_anchor=(-0.1, -0.15))
    return save(fig, path)


def plot(metrics: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = metrics["targets"]
    theta = np.radians([r["azimuth_deg"] for r in rows] + [rows[0]["azimuth_deg"]])
    fig = plt.figure(figsize=(6.0, 6.0))
    ax = fig.add_subplot(projection="polar")
    for key, style, label in (
        ("reach_gain_m", "k-o", "adaptation task (without − with)"),
        ("soft_torso_gain_m", "b--s", "soft torso orientation, no adaptation (without − soft)"),
    ):
        if key in rows[0]:
            ax.plot(theta, [100 * r[key] for r in rows] + [100 * rows[0][key]], style, label=label)
    for r in rows:
        note = "fell: " + ", ".join(r["fell"]) if r["fell"] else ""
        if not r["reached_with_adaptation"]:
            note = "not reached" + (f"\n{note}" if note else "")
        if note:
            ax.annotate(note, (math.radians(r["azimuth_deg"]), 0), fontsize=6, color="0.4")
    ax.set_title(
        f"Reach gain [cm] per azimuth (targets {metrics['radius_m']:g} m from the base, on the "
        f"ground; paper: +15 cm)",
        fontsize=9,
    )
    ax.legend(fontsize=7, loc="lower left", bbox_to_anchor=(-0.1, -0.15))
    return save(fig, path)


def run_experiment(
    out: Path,
    short: bool = False,
    scenario_path: str | None = None,
    radius: float = 1.10,
    height: float = 0.05,
    azimuths=AZIMUTHS,
    workers: int = 1,
    bisect: list | None = None,
    steps: int = 3,
    from_runs: str | None = None,
) -> dict:
    if scenario_path is not None:
        raise ValueError(
            "reach_sweep builds its targets on the shipped reach scenario (no --scenario)"
        )
    if bisect is not None:  # the farthest target reached per azimuth (`reach_radius`)
        lo, hi = bisect
        azimuths, steps = ((0,), 1) if short else (tuple(azimuths), steps)
        if from_runs is not None:  # a (partial) sweep's runs, summarized again
            rows = sweep_from_runs(Path(from_runs), height)
            metrics = bisection_metrics(rows, lo, hi, steps, height)
            out.mkdir(parents=True, exist_ok=True)
        else:
            metrics = bisection_sweep(azimuths, lo, hi, steps, height, out, workers)
        plot_bisection(metrics, out / f"{NAME}_bisection.png")
        write_metrics(out, metrics, PAPER)
        return {**metrics, **{f"paper_{k}": v for k, v in PAPER.items()}}
    azimuths, runs = ((0, 90), RUNS[:2]) if short else (tuple(azimuths), RUNS)
    metrics = sweep(azimuths, radius, height, runs, workers)
    out.mkdir(parents=True, exist_ok=True)
    plot(metrics, out / f"{NAME}.png")
    write_metrics(out, metrics, PAPER)
    return {**metrics, **{f"paper_{k}": v for k, v in PAPER.items()}}


OPTIONS = {
    "--radius": dict(
        type=float, default=1.10, help="m from the base's nominal position (default 1.10)"
    ),
    "--height": dict(type=float, default=0.05, help="m above the ground (default 0.05)"),
    "--azimuths": dict(type=float, nargs="+", default=list(AZIMUTHS), help="deg from the heading"),
    "--workers": dict(type=int, default=1, help="parallel simulations (default 1)"),
    "--bisect": dict(
        type=float,
        nargs=2,
        metavar=("LO", "HI"),
        help="find each azimuth's farthest reached target in [LO, HI] m instead (reach_radius)",
    ),
    "--steps": dict(type=int, default=3, help="bisection halvings (default 3)"),
    "--from-runs": dict(help="with --bisect: summarize this runs.jsonl (no simulation)"),
}


def main(argv=None) -> int:
    keys = (
        "reach_gain_m",
        "min_reach_gain_reached_m",
        "targets",
        "fell",
        "reach_radius_per_azimuth_m",
        "reach_gain_per_azimuth_m",
    )
    return experiment_main(__doc__, NAME, run_experiment, keys, argv, OPTIONS)


if __name__ == "__main__":
    raise SystemExit(main())
