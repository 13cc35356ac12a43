"""Door opening (Sec. V-C, Figs. 7 and 9): the robot takes the lever handle of a latched
spring-loaded door, unlocks it with a wrench planned offline (the handle pushed down and towards
the door) until its own estimates show the unlock, pushes the door open with a commanded contact
force whose direction and magnitude come from the estimated door angle and the handle's speed
error, and trots through the doorway.

    python -m experiments.door [--out out/door] [--short] [--scenario my.yaml | door_stuck]

Writes metrics.json (`door_unlocked_s`, `door_angle_max_deg` ≥ 70, `base_passed_door`,
`gripper_force_rel_error`: estimated vs commanded gripper force while pushing, …), the plot
door.png (like Fig. 9: the commanded and estimated forces on the gripper and on the left and
right front feet through the unlock phase, then the push, plus the door's and the handle's
angles and the base's distance to the door plane) and replay.html. The short form (`--short`) is
the same run (the experiment is one push through the door). `--scenario door_stuck`: a handle too
stiff for the planned wrench, which ends in DOOR_STUCK.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from alma.common.layouts import LAMBDA, POSE, WRENCH
from alma.manipulation.door import DOOR_STUCK, PUSH, STATUS, UNLOCK
from alma.scenario import load_scenario
from experiments.common import experiment_main, figure, run_scenario, save, write_metrics

NAME = "door"
PAPER = {"door_angle_max_deg": 70.0, "base_passed_door": True}
KEYS = (
    "unlock_start_s",
    "door_unlocked_s",
    "door_latch_released_s",
    "handle_angle_max_deg",
    "door_stuck",
    "door_stuck_s",
    "gripper_opened_s",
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
        "Unlatching a door, then pushing it open while trotting: commanded (dashed) vs estimated",
        height=2.0,
    )
    colours = ("tab:red", "tab:green", "tab:blue")
    rows = (
        ("gripper", cmd[WRENCH["force"]], est[LAMBDA["gripper_force"]]),
        ("left front foot", wbc[LAMBDA["LF"]], est[LAMBDA["LF"]]),
        ("right front foot", wbc[LAMBDA["RF"]], est[LAMBDA["RF"]]),
    )
    for ax, (name, c, e) in zip(axes, rows):
        for i, colour in enumerate(colours):
            ax.plot(t, e[i, :n], color=colour, lw=0.8, label=f"{'xyz'[i]} estimated")
            ax.plot(t, c[i, :n], color=colour, lw=1.2, ls="--", label=f"{'xyz'[i]} commanded")
        ax.set_ylabel(f"{name}\nforce [N]", fontsize=8)
    axes[0].legend(fontsize=6, ncol=6, loc="lower left")
    axes[0].set_ylim(-40, 40)
    ax = axes[3]
    leaf = get(f"object_poses_{scenario.door_opening.door}").data()[
        POSE.size + POSE["quaternion"].start : 2 * POSE.size
    ]  # the leaf's quaternion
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
    unlocking = status["unlock_start_s"][:n] > 0
    unlocked = status["unlocked_s"][:n]
    unlocking &= (unlocked <= 0) | (t <= unlocked)  # φ̂ is the unlock phase's estimate
    turn = np.where(unlocking, np.degrees(status["handle_angle_rad"][:n]), np.nan)
    ax.plot(t, turn, "tab:orange", lw=1, label="handle turn, estimated [deg]")
    ax.plot(t, 100 * past, "tab:purple", label="base past the door plane [cm]")
    ax.axhline(70, color="0.5", ls=":", lw=1, label="70°")
    ax.axhline(0, color="0.3", lw=0.6)
    pushing = np.abs(status["phase"][:n] - PUSH) < 0.5
    push = t[np.argmax(pushing)] if pushing.any() else None
    phase_unlock = np.flatnonzero(np.abs(status["phase"][:n] - UNLOCK) < 0.5)
    start = t[phase_unlock[0]] if phase_unlock.size else None
    for a in axes:
        if start is not None:  # the unlock phase
            a.axvspan(start, t[phase_unlock[-1]], color="tab:orange", alpha=0.12, lw=0)
        if push is not None:
            a.axvline(push, color="0.6", lw=0.8)  # the push starts
    if start is not None:
        axes[0].text(start, 32, " unlock", fontsize=7, color="0.4")
    if push is not None:
        axes[0].text(push, 24, " pushing", fontsize=7, color="0.4")
    stuck = np.flatnonzero(np.abs(status["phase"][:n] - DOOR_STUCK) < 0.5)
    if stuck.size:
        axes[0].text(t[stuck[0]], 32, " DOOR_STUCK: let go, stand", fontsize=7, color="0.4")
    ax.legend(fontsize=7, ncol=3)
    ax.set_xlabel("time [s]", fontsize=9)
    return save(fig, path)


def main(argv=None) -> int:
    return experiment_main(__doc__, NAME, run_experiment, KEYS, argv)


if __name__ == "__main__":
    raise SystemExit(main())
