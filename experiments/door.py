"""Door opening (Sec. V-C, Figs. 7 and 9): the robot takes the handle of a spring-loaded door,
pushes it open with a commanded contact force whose direction and magnitude come from the
estimated door angle and the handle's speed error, and trots through the doorway.

    python -m experiments.door [--out out/door] [--short] [--scenario my.yaml]

Writes metrics.json (`door_angle_max_deg` ≥ 70, `base_passed_door`, `gripper_force_rel_error`:
estimated vs commanded gripper force while pushing, …), the plot door.png (like Fig. 9: the
commanded and estimated forces on the gripper and on the left and right front feet, plus the
door's angle and the base's distance to the door plane) and replay.html. The short form
(`--short`) is the same run (the experiment is one push through the door).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from alma.manipulation.door import STATUS
from alma.scenario import load_scenario
from experiments.common import experiment_main, figure, run_scenario, save, write_metrics

NAME = "door"
PAPER = {"door_angle_max_deg": 70.0, "base_passed_door": True}
KEYS = (
    "door_angle_max_deg",
    "door_angle_final_deg",
    "door_angle_estimate_max_error_deg",
    "base_passed_door",
    "base_past_door_plane_m",
    "gripper_force_rel_error",
    "door_torque_rel_error",
    "gripper_force_commanded_max_N",
    "grasp_engaged_s",
    "push_start_s",
    "fell",
    "qp_failures",
    "fallback_ticks",
    "clamp_ticks",
)


def run_experiment(out: Path, short: bool = False, scenario_path: str | None = None) -> dict:
    scenario = load_scenario(scenario_path or NAME)
    out.mkdir(parents=True, exist_ok=True)
    result = run_scenario(scenario, out)
    plot(scenario, result, out / f"{NAME}.png")
    metrics = {k: result.metrics[k] for k in KEYS if k in result.metrics}
    write_metrics(out, metrics, PAPER)
    return {**metrics, **{f"paper_{k}": v for k, v in PAPER.items()}}


def plot(scenario, result, path: Path) -> Path:
    from pydrake.common.eigen_geometry import Quaternion
    from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

    ctx = result.simulator.get_context()
    logs = result.built.logs
    get = lambda n: logs[n].FindLog(ctx)  # noqa: E731
    t = get("door_status").sample_times()
    status = dict(zip(STATUS, get("door_status").data()))
    cmd, est, wbc = (
        get("gripper_wrench_ref").data(),
        get("estimated_contact_forces").data(),
        get("contact_wrenches").data(),
    )
    X = result.built.judged_state_log.FindLog(ctx).data()
    n = min(len(t), cmd.shape[1], est.shape[1], wbc.shape[1], X.shape[1])
    t = t[:n]
    obj = next(o for o in scenario.scene_objects if o.name == scenario.door_opening.door)
    X_DW = RigidTransform(RollPitchYaw(np.radians(obj.rpy_deg)), obj.xyz).inverse()
    past = np.array([X_DW.multiply(X[4:7, k])[0] for k in range(n)])
    fig, axes = figure(
        4,
        "Opening a spring-loaded door while trotting: commanded (dashed) vs estimated (solid) forces",
        height=2.0,
    )
    colours = ("tab:red", "tab:green", "tab:blue")
    rows = (
        ("gripper", cmd[3:6], est[15:18]),
        ("left front foot", wbc[0:3], est[0:3]),
        ("right front foot", wbc[3:6], est[3:6]),
    )
    for ax, (name, c, e) in zip(axes, rows):
        for i, colour in enumerate(colours):
            ax.plot(t, e[i, :n], color=colour, lw=0.8, label=f"{'xyz'[i]} estimated")
            ax.plot(t, c[i, :n], color=colour, lw=1.2, ls="--", label=f"{'xyz'[i]} commanded")
        ax.set_ylabel(f"{name}\nforce [N]", fontsize=8)
    axes[0].legend(fontsize=6, ncol=6, loc="lower left")
    axes[0].set_ylim(-40, 40)
    ax = axes[3]
    leaf = get(f"object_poses_{scenario.door_opening.door}").data()[10:14]  # the leaf's quaternion
    R0 = RotationMatrix(Quaternion(leaf[:, 0] / np.linalg.norm(leaf[:, 0])))
    true = [
        abs(
            RollPitchYaw(
                R0.inverse() @ RotationMatrix(Quaternion(leaf[:, k] / np.linalg.norm(leaf[:, k])))
            ).yaw_angle()
        )
        for k in range(min(n, leaf.shape[1]))
    ]
    ax.plot(t[: len(true)], np.degrees(true), color="0.6", lw=3, label="door angle [deg]")
    ax.plot(t, np.degrees(np.abs(status["door_angle_rad"][:n])), "k", lw=1, label="estimated")
    ax.plot(t, 100 * past, "tab:purple", label="base past the door plane [cm]")
    ax.axhline(70, color="0.5", ls=":", lw=1, label="70°")
    ax.axhline(0, color="0.3", lw=0.6)
    push = t[np.argmax(status["phase"][:n] > 2.5)] if np.any(status["phase"][:n] > 2.5) else None
    for a in axes:
        if push is not None:
            a.axvline(push, color="0.6", lw=0.8)  # force control starts
    axes[0].text(push if push is not None else 0, 32, " pushing", fontsize=7, color="0.4")
    ax.legend(fontsize=7, ncol=3)
    ax.set_xlabel("time [s]", fontsize=9)
    return save(fig, path)


def main(argv=None) -> int:
    return experiment_main(__doc__, NAME, run_experiment, KEYS, argv)


if __name__ == "__main__":
    raise SystemExit(main())
