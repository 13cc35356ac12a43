"""Payload with a human (Sec. V-B, Fig. 6): the robot picks a box up from a table together with
a simulated human (its controller is not told the mass), carries it where the human pulls (it
estimates the force on its gripper from its joint torques and trots that way) and puts it down
on a second table, opening its gripper.

    python -m experiments.payload_human [--out out/payload_human] [--short] [--scenario my.yaml]

Runs the scenario with a 3.3 kg box and again with 5 kg. Writes metrics.json (`box_lifted`,
`box_delivered`, `delivery_error_m`, `robot_weight_share`, `box_dropped`,
`human_path_tracking_error_m` — RMS distance between where the human holds the box and the
hand's path point —, `joint_speed_limit_violations`, …; the 5 kg run's with the suffix `_5kg`),
the plot (payload_human.png: the paths seen from above with the tables, the human's force vs the
robot's estimate, the weight shares, the box's height) and replay.html (3.3 kg). The short form
(`--short`): 3.3 kg only, the first 10 s (pick-up, lift, the pull starting).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from alma.common.layouts import LAMBDA
from alma.scenario import load_scenario
from experiments.common import experiment_main, run_scenario, save, write_metrics

NAME = "payload_human"
MASSES = (3.3, 5.0)
PAPER = {"box_mass_kg": 3.3, "box_dropped": False}
SHORT_DURATION = 10.0
KEYS = (
    "box_lifted",
    "box_delivered",
    "delivery_error_m",
    "robot_weight_share",
    "robot_weight_share_min",
    "human_weight_share",
    "payload_mass_estimate_kg",
    "box_opened_at_s",
    "box_phase_LIFT_s",
    "box_phase_CARRY_s",
    "box_phase_PLACE_s",
    "box_phase_DONE_s",
    "joint_speed_limit_violations",
    "box_dropped",
    "box_separation_max_m",
    "grip_force_max_N",
    "human_path_tracking_error_m",
    "human_lead_max_m",
    "human_cross_track_max_m",
    "human_path_final_error_m",
    "distance_travelled_m",
    "walking_time_s",
    "human_force_max_N",
    "fell",
    "qp_failures",
    "fallback_ticks",
)


def run_mass(
    mass: float,
    out: Path | None,
    scenario_path: str | None,
    duration: float | None,
    replay: str | None,
):
    scenario = load_scenario(scenario_path or NAME)
    box = next(o for o in scenario.scene_objects if o.name == scenario.human.object)
    box.mass_kg = mass
    return scenario, run_scenario(scenario, out, replay, duration)


def run_experiment(out: Path, short: bool = False, scenario_path: str | None = None) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    masses = MASSES[:1] if short else MASSES
    metrics, runs = {}, {}
    for i, mass in enumerate(masses):
        scenario, result = run_mass(
            mass,
            out,
            scenario_path,
            SHORT_DURATION if short else None,
            "replay.html" if i == 0 else None,
        )
        runs[mass] = (scenario, result)
        suffix = "" if i == 0 else f"_{mass:g}kg"
        metrics.update({f"{k}{suffix}": result.metrics[k] for k in KEYS if k in result.metrics})
        metrics[f"box_mass_kg{suffix}"] = mass
    plot(runs, out / f"{NAME}.png")
    write_metrics(out, metrics, PAPER)
    return {**metrics, **{f"paper_{k}": v for k, v in PAPER.items()}}


def _series(result):
    ctx = result.simulator.get_context()
    logs = result.built.logs
    get = lambda n: logs[n].FindLog(ctx)  # noqa: E731
    t = get("human").sample_times()
    hand, est, walk = (
        get("human").data(),
        get("estimated_contact_forces").data(),
        get("force_walking_status").data(),
    )
    cmd, box = (
        get("base_velocity_command").data(),
        get(f"object_poses_{result.built.manipulation.human_object}").data(),
    )
    X = result.built.judged_state_log.FindLog(ctx).data()
    n = min(
        len(t), hand.shape[1], est.shape[1], walk.shape[1], cmd.shape[1], box.shape[1], X.shape[1]
    )
    return t[:n], hand[:, :n], est[:, :n], walk[:, :n], cmd[:, :n], box[:, :n], X[:, :n]


def _held_point(box: np.ndarray, p_BQ) -> np.ndarray:
    """(3, T) where the human holds the box, from its logged poses [p; q_wxyz]."""
    from pydrake.common.eigen_geometry import Quaternion
    from pydrake.math import RigidTransform, RotationMatrix

    out = np.zeros((3, box.shape[1]))
    for k in range(box.shape[1]):
        q = box[3:7, k] / np.linalg.norm(box[3:7, k])
        out[:, k] = RigidTransform(RotationMatrix(Quaternion(q)), box[0:3, k]).multiply(
            np.asarray(p_BQ, float)
        )
    return out


def _tables(ax, scenario) -> None:
    """The tables' footprints (models/table.sdf: 0.30 × 0.45 m) and the place position."""
    from matplotlib.patches import Rectangle

    for o in scenario.scene_objects:
        if o.file == "table.sdf":
            x, y = o.xyz[0], o.xyz[1]
            ax.add_patch(Rectangle((x - 0.15, y - 0.225), 0.3, 0.45, color="0.8", zorder=0))
    if scenario.box_delivery is not None:
        p = scenario.box_delivery.place_position
        ax.plot(p[0], p[1], "kx", ms=9, mew=2, label="place position (grasp frame)")


def plot(runs, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(7.5, 11.0))
    grid = fig.add_gridspec(5, 1, height_ratios=[2.2, 1, 1, 1, 1])
    top = fig.add_subplot(grid[0])
    axes = [fig.add_subplot(grid[i]) for i in (1, 2, 3, 4)]
    for ax in [top] + axes:
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=8)
    colours = {3.3: "tab:blue", 5.0: "tab:orange"}
    _tables(top, next(iter(runs.values()))[0])
    for mass, (scenario, result) in runs.items():
        t, hand, est, walk, cmd, box, X = _series(result)
        c = colours.get(mass, "tab:green")
        label = f"{mass:g} kg"
        top.plot(
            hand[0],
            hand[1],
            color="k",
            lw=2.5,
            alpha=0.25,
            label="human's hand" if mass == 3.3 else None,
        )
        held = _held_point(box, scenario.human.grip_point)
        top.plot(held[0], held[1], color=c, lw=1.5, label=f"box where the human holds it, {label}")
        top.plot(X[4], X[5], color=c, ls="--", lw=1, label=f"base, {label}")
        f_true = np.linalg.norm(hand[3:5], axis=0)
        f_est = np.linalg.norm(est[LAMBDA["gripper_force"]][:2], axis=0)  # horizontal
        axes[0].plot(t, f_true, color=c, lw=2, alpha=0.35, label=f"human's pull, {label}")
        axes[0].plot(t, f_est, color=c, lw=0.8, label=f"estimated, {label}")
        weight = mass * 9.81
        robot = -est[LAMBDA["gripper_force"]][2] / weight
        axes[1].plot(t, robot, color=c, lw=0.8, label=f"robot (estimated), {label}")
        axes[1].plot(t, hand[5] / weight, color=c, lw=2, alpha=0.35, label=f"human, {label}")
        axes[2].plot(t, box[2], color=c, label=f"box centre, {label}")
        axes[3].plot(t, cmd[0], color=c, label=f"$v_x$, {label}")
        axes[3].plot(t, cmd[1], color=c, ls=":", label=f"$v_y$, {label}")
    fw = next(iter(runs.values()))[0].force_walking
    axes[0].axhline(fw.threshold, color="0.4", ls="--", lw=1, label="threshold")
    axes[1].axhline(0.4, color="0.4", ls="--", lw=1, label="40 %")
    axes[1].set_ylim(-0.2, 1.2)
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("x [m]", fontsize=9)
    top.set_ylabel("y [m]", fontsize=9)
    top.set_title(
        "Picking up, carrying and putting down a box with a human (tables grey)", fontsize=10
    )
    top.legend(fontsize=7, ncol=2)
    axes[0].set_ylabel("horizontal force\non the gripper [N]", fontsize=8)
    axes[1].set_ylabel("share of the\nbox's weight", fontsize=8)
    axes[2].set_ylabel("box height [m]", fontsize=8)
    axes[3].set_ylabel("commanded base\nvelocity [m/s]", fontsize=8)
    axes[3].set_xlabel("time [s]", fontsize=9)
    for ax in axes:
        ax.legend(fontsize=6, ncol=3)
    return save(fig, path)


def main(argv=None) -> int:
    return experiment_main(
        __doc__, NAME, run_experiment, [k + s for s in ("", "_5kg") for k in KEYS], argv
    )


if __name__ == "__main__":
    raise SystemExit(main())
