"""Reach with torso orientation adaptation (Sec. IV-B, Figs. 3 and 8): ground targets around the
robot, reached with and without the adaptation task (eq. 3).

    python -m experiments.reach_torso_adaptation [--out out/reach_torso_adaptation] [--short] [--scenario my.yaml]

The scenario is Table I's controller with the adaptation task added to level 2 (as in the
paper). Three runs:

* `with_adaptation`: the scenario;
* `without_adaptation`: the adaptation task off, nothing else changed (Table I's controller);
* `soft_torso`: the adaptation task off and the torso orientation task's weight lowered to
  `SOFT_TORSO_WEIGHT` (Table I's is 1.0), so the gripper task alone tilts the torso: the other
  way to let the base help the arm, for comparison.

Each pair of equal consecutive gripper waypoints in the scenario is a target's hold window (from
1 s after the arrival); the mean gripper-to-target distance over it is measured in every run.
metrics.json: `reach_gain_m` = mean distance without − with adaptation, the adaptation task's
share (the paper: +0.15 m); `soft_torso_gain_m` = without_adaptation − soft_torso; per target
and per run beside them. Also the plot (reach_torso_adaptation.png: distance to the target and torso pitch/roll over
time) and one replay per run. The short form (`--short`) holds only the first target and runs
the two runs of `reach_gain_m`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RollPitchYaw

from alma.control.wbc_config import _default_gains
from alma.metrics.manipulation import gripper_positions
from alma.scenario import load_scenario
from experiments.common import experiment_main, figure, run_scenario, save, write_metrics

NAME = "reach_torso_adaptation"
PAPER = {"reach_gain_m": 0.15}


SETTLE_S = 1.0  # a hold is measured from this long after the gripper reference arrives


def hold_windows(waypoints) -> list[tuple[float, float]]:
    """(t0, t1) of each hold: consecutive waypoints with the same pose, from `SETTLE_S` after the
    first (at most half the hold) to the second."""
    wps = sorted(waypoints, key=lambda w: w.t)
    return [
        (a.t + min(SETTLE_S, (b.t - a.t) / 2), b.t)
        for a, b in zip(wps, wps[1:])
        if a.xyz == b.xyz and a.rpy_deg == b.rpy_deg and b.t > a.t
    ]


RUNS = ("with_adaptation", "without_adaptation", "soft_torso")  # (module docstring)
SOFT_TORSO_WEIGHT = 0.02


def variant(scenario, run: str):
    """The scenario as `run` (module docstring) has it."""
    if run in ("without_adaptation", "soft_torso"):
        scenario.controller.torso_adaptation = False
    if run == "soft_torso":
        g = scenario.controller.gains.get(
            "torso_orientation", _default_gains()["torso_orientation"]
        )
        scenario.controller.gains["torso_orientation"] = dataclasses.replace(
            g, weight=SOFT_TORSO_WEIGHT
        )
    return scenario


def reach_run(
    run: str,
    scenario_path: str | None = None,
    out: Path | None = None,
    duration: float | None = None,
    scenario=None,
    replay: str | None = None,
):
    """(times, distance to the target (T,), torso roll-pitch (T, 2), hold windows, metrics) of `run`
    (on `scenario` if given, else the one at `scenario_path`, else the shipped one)."""
    scenario = variant(
        scenario if scenario is not None else load_scenario(scenario_path or NAME), run
    )
    replay = replay if replay is not None else f"replay_{run}.html"
    result = run_scenario(scenario, out, replay, duration)
    ctx = result.simulator.get_context()
    log = result.built.judged_state_log.FindLog(ctx)
    t, X = log.sample_times(), log.data()
    ref = result.built.logs["gripper_ref"].FindLog(ctx).data()
    n = min(X.shape[1], ref.shape[1])
    d = np.linalg.norm(gripper_positions(X[:, :n]) - ref[:3, :n].T, axis=1)
    rp = np.array(
        [
            [
                RollPitchYaw(Quaternion(X[0:4, k] / np.linalg.norm(X[0:4, k]))).roll_angle(),
                RollPitchYaw(Quaternion(X[0:4, k] / np.linalg.norm(X[0:4, k]))).pitch_angle(),
            ]
            for k in range(n)
        ]
    )
    windows = [
        w for w in hold_windows(scenario.references.gripper_waypoints) if w[1] <= t[n - 1] + 1e-9
    ]
    return t[:n], d, rp, windows, result.metrics


def _gain(per: dict, worse: str, better: str) -> tuple[list, float]:
    """Per target and mean: how much closer `better` gets than `worse`."""
    return [w - b for w, b in zip(per[worse], per[better])], float(
        np.mean(per[worse]) - np.mean(per[better])
    )


def run_experiment(out: Path, short: bool = False, scenario_path: str | None = None) -> dict:
    scenario = load_scenario(scenario_path or NAME)
    windows = hold_windows(scenario.references.gripper_waypoints)
    duration = windows[0][1] if short else None
    runs = {r: reach_run(r, scenario_path, out, duration) for r in (RUNS[:2] if short else RUNS)}
    per = {
        k: [float(np.mean(r[1][(r[0] >= lo) & (r[0] <= hi)])) for lo, hi in r[3]]
        for k, r in runs.items()
    }
    metrics = {f"distance_{k}_m": v for k, v in per.items()}
    metrics["reach_gain_per_target_m"], metrics["reach_gain_m"] = _gain(
        per, "without_adaptation", "with_adaptation"
    )
    if "soft_torso" in per:
        metrics["soft_torso_gain_per_target_m"], metrics["soft_torso_gain_m"] = _gain(
            per, "without_adaptation", "soft_torso"
        )
    results = [r[4] for r in runs.values()]
    metrics.update(
        fell=any(m["fell"] for m in results),
        qp_failures=sum(int(m.get("qp_failures", 0)) for m in results),
        fallback_ticks=sum(int(m.get("fallback_ticks", 0)) for m in results),
        clamp_ticks=sum(int(m.get("clamp_ticks", 0)) for m in results),
    )
    plot(runs, out / f"{NAME}.png", metrics)
    write_metrics(out, metrics, PAPER)
    return {**metrics, **{f"paper_{k}": v for k, v in PAPER.items()}}


def plot(runs, path: Path, metrics: dict) -> Path:
    fig, (a, b) = figure(
        2,
        f"Reaching ground targets: the torso orientation adaptation task gains "
        f"{100 * metrics['reach_gain_m']:.0f} cm of reach (paper: 15 cm)",
    )
    labels = {
        "with_adaptation": "with adaptation",
        "without_adaptation": "without (Table I)",
        "soft_torso": f"without, torso orientation weight {SOFT_TORSO_WEIGHT:g}",
    }
    for run, style in zip(RUNS, ("-", "--", ":")):
        if run not in runs:
            continue
        t, d, rp, windows, _ = runs[run]
        label = labels[run]
        a.plot(t, 100 * d, "k" + style, label=label)
        b.plot(t, np.degrees(rp[:, 1]), "tab:blue", ls=style, label=f"pitch, {label}")
        b.plot(t, np.degrees(rp[:, 0]), "tab:red", ls=style, label=f"roll, {label}")
    for lo, hi in runs["with_adaptation"][3]:
        a.axvspan(lo, hi, color="0.9")
    a.set_ylabel("gripper to target [cm]", fontsize=9)
    b.set_ylabel("torso [deg]", fontsize=9)
    b.set_xlabel("time [s]", fontsize=9)
    a.legend(fontsize=8)
    b.legend(fontsize=7, ncol=2)
    return save(fig, path)


def main(argv=None) -> int:
    return experiment_main(
        __doc__,
        NAME,
        run_experiment,
        (
            "reach_gain_m",
            "reach_gain_per_target_m",
            "soft_torso_gain_m",
            "distance_with_adaptation_m",
            "distance_without_adaptation_m",
            "distance_soft_torso_m",
            "fell",
        ),
        argv,
    )


if __name__ == "__main__":
    raise SystemExit(main())
