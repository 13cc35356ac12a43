"""Fixed gripper while trotting (Sec. V-A, Figs. 4 and 5): the gripper is commanded to stay at
its pose in the inertial frame I while the torso trots away and back.

    python -m experiments.fixed_gripper_trot [--out out/fixed_gripper_trot] [--short] [--scenario my.yaml]

Writes metrics.json (`torso_travel_m`: max horizontal displacement of the base from r_IB0;
`gripper_max_deviation_m`: max |r_IG − r_IG0|; the paper: 0.55 m and ≤ 0.02 m), the plot of
r_IB − r_IB0 and r_IG − r_IG0 over time (fixed_gripper_trot.png, like Fig. 5) and replay.html.
The short form (`--short`) stops after the trot away (5.5 s).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from alma.metrics_manipulation import gripper_positions
from alma.scenario import load_scenario
from experiments.common import experiment_main, figure, run_scenario, save, write_metrics

NAME = "fixed_gripper_trot"
PAPER = {"torso_travel_m": 0.55, "gripper_max_deviation_m": 0.02}
SHORT_DURATION = 5.5
SETTLE_S = 0.5  # r_IB0, r_IG0 are taken here (after the landing), as the metrics do


def run_experiment(out: Path, short: bool = False, scenario_path: str | None = None) -> dict:
    scenario = load_scenario(scenario_path or NAME)
    out.mkdir(parents=True, exist_ok=True)
    result = run_scenario(scenario, out, duration=SHORT_DURATION if short else None)
    ctx = result.simulator.get_context()
    log = result.built.judged_state_log.FindLog(ctx)
    t, X = log.sample_times(), log.data()
    plot(t, X, out / f"{NAME}.png", result.metrics)
    write_metrics(out, result.metrics, PAPER)
    return {**result.metrics, **{f"paper_{k}": v for k, v in PAPER.items()}}


def plot(t, X, path: Path, metrics: dict) -> Path:
    k0 = int(np.searchsorted(t, SETTLE_S))
    p_G = gripper_positions(X)
    dB = X[4:7].T - X[4:7, k0]
    dG = p_G - p_G[k0]
    fig, (a, b) = figure(
        2,
        f"Gripper fixed in I while trotting: torso travels {metrics['torso_travel_m']:.2f} m, "
        f"gripper deviates ≤ {1000 * metrics['gripper_max_deviation_m']:.1f} mm",
    )
    for i, (axis, colour) in enumerate(zip("xyz", ("tab:red", "tab:green", "tab:blue"))):
        a.plot(t, dB[:, i], color=colour, label=f"{axis}")
        b.plot(t, 1000 * dG[:, i], color=colour, label=f"{axis}")
    a.set_ylabel(r"$r_{IB} - r_{IB_0}$ [m]", fontsize=9)
    b.set_ylabel(r"$r_{IG} - r_{IG_0}$ [mm]", fontsize=9)
    b.set_xlabel("time [s]", fontsize=9)
    a.legend(fontsize=8, ncol=3, loc="lower left")
    b.axhline(20, color="0.5", ls=":", lw=1)
    b.axhline(-20, color="0.5", ls=":", lw=1, label="paper's bound (±2 cm)")
    b.set_ylim(-25, 25)
    b.legend(fontsize=8, ncol=4, loc="lower left")
    return save(fig, path)


def main(argv=None) -> int:
    return experiment_main(
        __doc__,
        NAME,
        run_experiment,
        (
            "torso_travel_m",
            "torso_path_length_m",
            "gripper_max_deviation_m",
            "gripper_rms_deviation_m",
            "fell",
            "qp_failures",
            "fallback_ticks",
        ),
        argv,
    )


if __name__ == "__main__":
    raise SystemExit(main())
