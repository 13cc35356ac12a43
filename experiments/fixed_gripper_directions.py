"""Fixed gripper while trotting away in 8 directions (issue 17 item 4): the gripper is held at
its pose in I (as in `fixed_gripper_trot`) while the base is commanded 1 m away, at azimuth θ
from the heading (0: forward, 90: left), and the reach governor (`locomotion.reach_limit`) slows
and stops the base where the arm would run out of reach.

    python -m experiments.fixed_gripper_directions [--out out/fixed_gripper_directions] [--short]
        [--scenario my.yaml] [--azimuths 0 45 ...] [--workers 1]

Each run is the shipped `fixed_gripper_trot` (or `--scenario`) with its commands replaced: from
`START_S`, `SPEED` m/s towards θ for 1 m / `SPEED`, then stand still for `REST_S`. metrics.json:
per direction `gripper_max_deviation_m` (true state), `torso_travel_m`, the base's final
displacement, `reach_limited_s` and the clearance to the workspace band; their worst case
beside them. fixed_gripper_directions.png: the base paths from above with the stops and the
gripper's deviation over time per direction. `--short`: backwards only, 0.5 m commanded (the
direction the arm runs out of reach first: the held wrist centre is in front of the shoulder).
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from alma.metrics.manipulation import gripper_positions
from alma.planning.config import VelocityCommand
from alma.scenario import load_scenario
from experiments.common import experiment_main, run_scenario, save, write_metrics

NAME = "fixed_gripper_directions"
BASE = "fixed_gripper_trot"
AZIMUTHS = (0, 45, 90, 135, 180, 225, 270, 315)
SHORT_AZIMUTHS, SHORT_DISTANCE = (180,), 0.5
START_S, SPEED, DISTANCE, REST_S = 1.5, 0.2, 1.0, 2.0
SETTLE_S = 0.5  # (as `fixed_gripper_trot`'s metrics)
PAPER = {"gripper_max_deviation_m": 0.02}


def direction_scenario(azimuth_deg: float, distance: float = DISTANCE, scenario_path=None):
    """The fixed-gripper scenario commanded `distance` towards `azimuth_deg` (docstring)."""
    s = load_scenario(scenario_path or BASE)
    a = math.radians(azimuth_deg)
    vx, vy = SPEED * math.cos(a), SPEED * math.sin(a)
    t_stop = START_S + distance / SPEED
    s.locomotion.commands = [
        VelocityCommand(t=0.0),
        VelocityCommand(t=START_S, vx=vx, vy=vy),
        VelocityCommand(t=t_stop),
    ]
    s.duration = t_stop + REST_S
    s.name = f"{NAME}_{azimuth_deg:g}"
    return s


def one_run(args) -> dict:
    """A direction's metrics, with the base path and the gripper's deviation over time."""
    azimuth, distance, scenario_path = args
    result = run_scenario(direction_scenario(azimuth, distance, scenario_path), None, replay="")
    log = result.built.judged_state_log.FindLog(result.simulator.get_context())
    t, X = log.sample_times(), log.data()
    k0 = int(np.searchsorted(t, SETTLE_S))
    base = X[4:6].T - X[4:6, k0]
    p_G = gripper_positions(X)
    m = result.metrics
    keys = (
        "gripper_max_deviation_m",
        "gripper_rms_deviation_m",
        "torso_travel_m",
        "reach_limited_s",
        "reach_limited_time_s",
        "reach_min_scale",
        "reach_outer_clearance_min_m",
        "reach_inner_clearance_min_m",
        "fell",
        "fallback_ticks",
        "joint_speed_limit_violations",
    )
    row = {"azimuth_deg": azimuth, **{k: m.get(k) for k in keys}}
    row["base_final_displacement_m"] = [float(x) for x in base[-1]]
    row["_trace"] = (t, base, np.linalg.norm(p_G - p_G[k0], axis=1))
    return row


def plot(rows: list[dict], path: Path, distance: float) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11.0, 5.0))
    colours = plt.cm.hsv(np.linspace(0.0, 1.0, len(rows), endpoint=False))
    for row, c in zip(rows, colours):
        t, base, dev = row["_trace"]
        th = math.radians(row["azimuth_deg"])
        a.plot([0, distance * math.cos(th)], [0, distance * math.sin(th)], ":", color=c, lw=1)
        a.plot(base[:, 0], base[:, 1], color=c, lw=1.2)
        a.plot(*base[-1], "o", color=c)
        label = f"{row['azimuth_deg']:g}°: {1000 * row['gripper_max_deviation_m']:.1f} mm"
        b.plot(t, 1000 * dev, color=c, label=label)
    a.plot(0, 0, "k+", ms=12)
    a.set_aspect("equal")
    a.set_xlabel("base x − x₀ [m] (forward)", fontsize=9)
    a.set_ylabel("base y − y₀ [m] (left)", fontsize=9)
    a.set_title(f"base paths (dotted: the {distance:g} m commanded; dot: the stop)", fontsize=9)
    b.axhline(20, color="0.5", ls="--", lw=1, label="paper's bound (2 cm)")
    b.set_xlabel("time [s]", fontsize=9)
    b.set_ylabel("|r_IG − r_IG0| [mm] (true state)", fontsize=9)
    b.set_title("gripper deviation from its held position", fontsize=9)
    b.legend(fontsize=7, ncol=2)
    for ax in (a, b):
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=8)
    return save(fig, path)


def run_experiment(
    out: Path, short: bool = False, scenario_path=None, azimuths=AZIMUTHS, workers: int = 1
) -> dict:
    azimuths, distance = (SHORT_AZIMUTHS, SHORT_DISTANCE) if short else (azimuths, DISTANCE)
    jobs = [(a, distance, scenario_path) for a in azimuths]
    if workers > 1:
        with ProcessPoolExecutor(workers) as pool:
            rows = list(pool.map(one_run, jobs))
    else:
        rows = [one_run(j) for j in jobs]
    out.mkdir(parents=True, exist_ok=True)
    plot(rows, out / f"{NAME}.png", distance)
    for row in rows:
        row.pop("_trace")
    metrics = {
        "commanded_distance_m": distance,
        "directions": rows,
        "gripper_max_deviation_m": max(r["gripper_max_deviation_m"] for r in rows),
        "deviation_per_azimuth_m": [r["gripper_max_deviation_m"] for r in rows],
        "travel_per_azimuth_m": [r["torso_travel_m"] for r in rows],
        "reach_limited_per_azimuth": [r["reach_limited_s"] is not None for r in rows],
        "fell": any(r["fell"] for r in rows),
        "fallback_ticks": sum(int(r["fallback_ticks"] or 0) for r in rows),
    }
    write_metrics(out, metrics, PAPER)
    return {**metrics, **{f"paper_{k}": v for k, v in PAPER.items()}}


OPTIONS = {
    "--azimuths": dict(type=float, nargs="+", default=list(AZIMUTHS), help="deg from the heading"),
    "--workers": dict(type=int, default=1, help="parallel simulations (default 1)"),
}


def main(argv=None) -> int:
    keys = (
        "gripper_max_deviation_m",
        "deviation_per_azimuth_m",
        "travel_per_azimuth_m",
        "reach_limited_per_azimuth",
        "fell",
    )
    return experiment_main(__doc__, NAME, run_experiment, keys, argv, OPTIONS)


if __name__ == "__main__":
    raise SystemExit(main())
