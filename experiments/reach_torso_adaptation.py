"""Reach with torso orientation adaptation (Sec. IV-B, Figs. 3 and 8): ground targets around the
robot, reached with and without the adaptation task (eq. 3).

    python -m experiments.reach_torso_adaptation [--out out/reach_torso_adaptation] [--short] [--scenario my.yaml]

Each pair of equal consecutive gripper waypoints in the scenario is a target's hold window (from
1 s after the arrival); the mean gripper-to-target distance over it is measured in both variants. Writes
metrics.json (`reach_gain_m`: mean distance without − with adaptation; the paper: +0.15 m), the
plot (reach_torso_adaptation.png: distance to the target and torso pitch/roll over time, both
variants) and one replay per variant. The short form (`--short`) holds only the first target.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RollPitchYaw

from alma.control.wbc_config import _default_gains
from alma.metrics_manipulation import gripper_positions
from alma.scenario import load_scenario
from experiments.common import experiment_main, figure, run_scenario, save, write_metrics

NAME = "reach_torso_adaptation"
PAPER = {"reach_gain_m": 0.15}


SETTLE_S = 1.0  # a hold is measured from this long after the gripper reference arrives


def hold_windows(waypoints) -> list[tuple[float, float]]:
    """(t0, t1) of each hold: consecutive waypoints with the same pose, from `SETTLE_S` after the
    first (at most half the hold) to the second."""
    wps = sorted(waypoints, key=lambda w: w.t)
    return [(a.t + min(SETTLE_S, (b.t - a.t) / 2), b.t) for a, b in zip(wps, wps[1:])
            if a.xyz == b.xyz and a.rpy_deg == b.rpy_deg and b.t > a.t]


def without_adaptation(scenario):
    """The same scenario with the adaptation task off and the torso orientation task at its default."""
    scenario.controller.torso_adaptation = False
    scenario.controller.gains["torso_orientation"] = _default_gains()["torso_orientation"]
    return scenario


def reach_run(adaptation: bool, scenario_path: str | None = None, out: Path | None = None, duration: float | None = None):
    """(times, distance to the target (T,), torso roll-pitch (T, 2), hold windows, metrics)."""
    scenario = load_scenario(scenario_path or NAME)
    if not adaptation:
        scenario = without_adaptation(scenario)
    replay = f"replay_{'with' if adaptation else 'without'}_adaptation.html"
    result = run_scenario(scenario, out, replay, duration)
    ctx = result.simulator.get_context()
    log = result.built.state_log.FindLog(ctx)
    t, X = log.sample_times(), log.data()
    ref = result.built.logs["gripper_ref"].FindLog(ctx).data()
    n = min(X.shape[1], ref.shape[1])
    d = np.linalg.norm(gripper_positions(X[:, :n]) - ref[:3, :n].T, axis=1)
    rp = np.array([[RollPitchYaw(Quaternion(X[0:4, k] / np.linalg.norm(X[0:4, k]))).roll_angle(),
                    RollPitchYaw(Quaternion(X[0:4, k] / np.linalg.norm(X[0:4, k]))).pitch_angle()] for k in range(n)])
    windows = [w for w in hold_windows(scenario.references.gripper_waypoints) if w[1] <= t[n - 1] + 1e-9]
    return t[:n], d, rp, windows, result.metrics


def reach_distances(adaptation: bool, record: Path | None = None, scenario_path: str | None = None,
                    duration: float | None = None) -> list[float]:
    """Mean gripper-to-target distance in each target's hold window."""
    out = record.parent if record is not None else None
    t, d, _, windows, _ = reach_run(adaptation, scenario_path, out, duration)
    return [float(np.mean(d[(t >= lo) & (t <= hi)])) for lo, hi in windows]


def run_experiment(out: Path, short: bool = False, scenario_path: str | None = None) -> dict:
    scenario = load_scenario(scenario_path or NAME)
    windows = hold_windows(scenario.references.gripper_waypoints)
    duration = windows[0][1] if short else None
    runs = {a: reach_run(a, scenario_path, out, duration) for a in (True, False)}
    per = {a: [float(np.mean(r[1][(r[0] >= lo) & (r[0] <= hi)])) for lo, hi in r[3]] for a, r in runs.items()}
    metrics = {
        "distance_with_adaptation_m": per[True],
        "distance_without_adaptation_m": per[False],
        "reach_gain_per_target_m": [w - a for a, w in zip(per[True], per[False])],
        "reach_gain_m": float(np.mean(per[False]) - np.mean(per[True])),
        "fell": bool(runs[True][4]["fell"] or runs[False][4]["fell"]),
        "qp_failures": int(runs[True][4].get("qp_failures", 0) + runs[False][4].get("qp_failures", 0)),
        "fallback_ticks": int(runs[True][4].get("fallback_ticks", 0) + runs[False][4].get("fallback_ticks", 0)),
    }
    plot(runs, out / f"{NAME}.png", metrics)
    write_metrics(out, metrics, PAPER)
    return {**metrics, **{f"paper_{k}": v for k, v in PAPER.items()}}


def plot(runs, path: Path, metrics: dict) -> Path:
    fig, (a, b) = figure(2, f"Reaching ground targets: torso orientation adaptation gains "
                            f"{100 * metrics['reach_gain_m']:.0f} cm of reach (paper: 15 cm)")
    for adaptation, style in ((True, "-"), (False, "--")):
        t, d, rp, windows, _ = runs[adaptation]
        label = "with adaptation" if adaptation else "without"
        a.plot(t, 100 * d, "k" + style, label=label)
        b.plot(t, np.degrees(rp[:, 1]), "tab:blue", ls=style, label=f"pitch, {label}")
        b.plot(t, np.degrees(rp[:, 0]), "tab:red", ls=style, label=f"roll, {label}")
    for lo, hi in runs[True][3]:
        a.axvspan(lo, hi, color="0.9")
    a.set_ylabel("gripper to target [cm]", fontsize=9)
    b.set_ylabel("torso [deg]", fontsize=9)
    b.set_xlabel("time [s]", fontsize=9)
    a.legend(fontsize=8)
    b.legend(fontsize=7, ncol=2)
    return save(fig, path)


def main(argv=None) -> int:
    return experiment_main(__doc__, NAME, run_experiment, ("reach_gain_m", "reach_gain_per_target_m", "distance_with_adaptation_m",
                                                                  "distance_without_adaptation_m", "fell"), argv)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
