"""The whole-body controller's degradation ladder: what a tick does when it cannot do everything
(`wbc.WholeBodyControl`; the compiled core mirrors it in cpp/src/wbc.cpp).

(a) Priority 1 without an exact solution (its equations of motion, contact constraints, torque
    and speed limits and friction cones conflict): its minimum-violation solution is used, the
    lower levels solved in its nullspace (`hqp`), τ clamped; status 3, the worst row named
    (`priority_one_violation`), counted (`relaxed_ticks`).
(b) The gripper's tasks cannot be met within the arm's limits (after a tick with an arm joint
    on its speed or torque limit and the gripper task's residual beyond `arm_yield_residual`):
    the arm yields. Its reference is relaxed toward where the gripper is, to within
    `arm_yield_error_m` / `arm_yield_error_rad` of it: with the least such y ∈ [0, 1)
    (`tasks.yield_fraction`), (x_des, ẋ_des, ẍ_des) → (x + (1 − y)(x_des − x), (1 − y) ẋ_des,
    (1 − y) ẍ_des), so the arm keeps moving toward its reference, with a bounded error and the
    feedback's damping −K_d ẋ, and does not whip when the limit lets go. The legs' tasks keep
    their priority. Counted per tick (`arm_yield_ticks`).
(c) The posture-holding fallback only for a non-finite state, input or result, a real fall
    (base tilt beyond `abort_tilt`), and a highest-level solver error lasting more than
    `solver_error_ticks` ticks; before that, the last command is held (status 4). A fast joint
    alone is counted (`abort_speed_spikes`), never acted on.
"""

from __future__ import annotations

import numpy as np

from alma.control.wbc_config import TASK_NAMES, Wbc
from alma.control.wbc_status import STATUS_SOLVER_HOLD

_GRIPPER_MOTION = TASK_NAMES.index("gripper_motion")
AT_LIMIT = 1.0 - 1e-3  # a joint at this fraction of its speed (or torque) bound is on it


def hold_output(tau_last: np.ndarray, model, message: str) -> dict:
    """Rung c: the fields of the output that holds the last command (a solver error)."""
    return dict(
        tau=tau_last.copy(),
        tau_demand=tau_last.copy(),
        wrenches=np.zeros(3 * len(model.legs) + 6),
        udot=np.zeros(model.nv),
        status=STATUS_SOLVER_HOLD,
        message=f"last command held: {message}",
        solve_time_s=0.0,
        task_errors=np.zeros(len(TASK_NAMES)),
        clamped=0,
    )


def arm_yield_update(cfg: Wbc, wrench_mode: bool, errors, speed_ratio, torque_ratio) -> float:
    """Rung b: whether the arm yields next tick (1.0) from this tick's solution: `errors` per
    task (TASK_NAMES order), the arm joints' |q̇ + q̈Δt| / v_max and |τ_d| / τ_max."""
    saturated = (
        not wrench_mode
        and errors[_GRIPPER_MOTION] > cfg.arm_yield_residual
        and bool(np.any(speed_ratio >= AT_LIMIT) or np.any(torque_ratio >= AT_LIMIT))
    )
    return 1.0 if saturated else 0.0


def priority_one_violation(report, task, level, tol: float = 1e-6):
    """Why the top level's optimum is not an exact solution (None: it is), as (message, task
    index in TASK_NAMES, row in that task) of its worst row. Its equalities are the equations
    of motion and contact constraints, its inequalities torque and speed limits and friction
    cones: a residual or slack beyond round-off means they conflict (e.g. a minimum normal
    force the robot's weight cannot provide). The cascade's answer is then the minimum-violation
    solution, the lower levels solved in its nullspace (`hqp`), and τ is clamped (rung a)."""
    if report.status != "optimal":
        return None
    e = report.eq_error
    if e.size and float(np.abs(e).max()) > tol * (1.0 + float(np.abs(task.b).max())):
        i = int(np.argmax(np.abs(e)))
        name, row = level.row_owner(i, equality=True)
        why = f"equality residual {float(abs(e[i])):.3g} at {name}[{row}]"
    else:
        w = report.slacks
        if not (w.size and float((w / (1.0 + np.abs(task.d))).max()) > tol):
            return None
        i = int(np.argmax(w))
        name, row = level.row_owner(i, equality=False)
        n = int(np.count_nonzero(w / (1.0 + np.abs(task.d)) > tol))
        why = f"inequality violation {float(w[i]):.3g} at {name}[{row}] ({n} rows)"
    return f"priority 1 relaxed: {why}", TASK_NAMES.index(name), row
