"""Named layouts of the whole-body controller's state and diagnostics (one place for both backends).

`memory_fields(n_joints, nv, n_arm)`: the persistent memory of one tick (the Python reference
`wbc.WholeBodyControl` and the compiled core `alma._native.WholeBodyCore` read and write the same
names at the same offsets; a test checks the two layouts are equal):

    q_hold (n_j)          the joint posture the fallback holds (the last good tick's q_j)
    tau_last (n_j)        the last command τ (stands in for unmeasured torques)
    over_speed, abort_speed_spikes, ticks
    observer_running, observer_t, observer_M (n_arm × nv, row-major), observer_h (nv),
    observer_u (nv), observer_r (n_arm)           the arm's momentum observer
    payload_started, payload_t, payload_mass, payload_c_G (3), payload_N (3 × 3), payload_b (3)
    solver_errors         consecutive ticks the highest level's solver failed (rung c)
    relaxed_ticks, relaxed_task, relaxed_row      priority 1 relaxed (rung a): how often, and
                          the worst violated row of the last time (TASK_NAMES index, its row)
    solver_hold_ticks     ticks the last command was held for a solver error (rung c)
    arm_yield, arm_yield_ticks                    1 when the arm yields this tick (its
                          reference relaxed toward the gripper, rung b), and the ticks it did

`STATUS` is the `status` output port ([code, solve time s, QP failures, fallback ticks, clamp
ticks]; the LCM status channel carries it), `DIAGNOSTICS` the `diagnostics` port: the fallback
bookkeeping (whether it is engaged, how often it engaged, when first and why, as a reason code of
`FALLBACK_REASONS` with one detail number), the touchdown speed spikes, and the last update's cost
(seconds: the tick as called; reading the inputs, which evaluates the systems upstream; the
whole LeafSystem update).
"""

from __future__ import annotations

import numpy as np

from alma.control.references import PORT_SIZES
from alma.estimation.estimator_layout import DIVERGED_REASONS

# the tick's status codes (the `status` port's first entry); the degradation ladder's rungs:
# 3, priority 1 has no exact solution and its minimum-violation one is used (rung a); 4, the
# highest level's solver failed and the last command is held, for at most
# `Wbc.solver_error_ticks` ticks before the fallback (rung c)
STATUS_OK, STATUS_LOWER_LEVEL_FAILED, STATUS_FALLBACK = 0, 1, 2
STATUS_PRIORITY1_RELAXED, STATUS_SOLVER_HOLD = 3, 4


def _slices(fields) -> dict[str, slice]:
    out, o = {}, 0
    for name, n in fields:
        out[name], o = slice(o, o + n), o + n
    return out


def memory_fields(n_joints: int, nv: int, n_arm: int) -> tuple[tuple[str, int], ...]:
    return (
        ("q_hold", n_joints),
        ("tau_last", n_joints),
        ("over_speed", 1),
        ("abort_speed_spikes", 1),
        ("ticks", 1),
        ("observer_running", 1),
        ("observer_t", 1),
        ("observer_M", n_arm * nv),
        ("observer_h", nv),
        ("observer_u", nv),
        ("observer_r", n_arm),
        ("payload_started", 1),
        ("payload_t", 1),
        ("payload_mass", 1),
        ("payload_c_G", 3),
        ("payload_N", 9),
        ("payload_b", 3),
        ("solver_errors", 1),
        ("relaxed_ticks", 1),
        ("relaxed_task", 1),
        ("relaxed_row", 1),
        ("solver_hold_ticks", 1),
        ("arm_yield", 1),
        ("arm_yield_ticks", 1),
    )


def memory_layout(n_joints: int, nv: int, n_arm: int) -> dict[str, slice]:
    """name -> slice of the memory vector."""
    return _slices(memory_fields(n_joints, nv, n_arm))


STATUS_FIELDS = ("code", "solve_time_s", "qp_failures", "fallback_ticks", "clamp_ticks")
STATUS = {name: i for i, name in enumerate(STATUS_FIELDS)}
STATUS_SIZE = len(STATUS_FIELDS)

DIAGNOSTICS_FIELDS = (
    "in_fallback",
    "fallback_engagements",
    "fallback_first_s",
    "fallback_first_reason",
    "fallback_first_detail",
    "last_reason",
    "last_detail",
    "abort_speed_spikes",
    "tick_s",
    "inputs_s",
    "update_s",
)
# The degradation ladder's counters (copied from the memory each tick): priority 1 relaxed (the
# ticks, and the last worst row: its task's index in TASK_NAMES and its row in the task), the
# ticks the last command was held for a solver error, whether the arm yields and its ticks.
LADDER_FIELDS = (
    "priority1_relaxed_ticks",
    "priority1_relaxed_task",
    "priority1_relaxed_row",
    "solver_hold_ticks",
    "arm_yield",
    "arm_yield_ticks",
)
LADDER_MEMORY = (
    "relaxed_ticks",
    "relaxed_task",
    "relaxed_row",
    "solver_hold_ticks",
    "arm_yield",
    "arm_yield_ticks",
)
DIAGNOSTICS_FIELDS = DIAGNOSTICS_FIELDS + LADDER_FIELDS
DIAGNOSTICS = {name: i for i, name in enumerate(DIAGNOSTICS_FIELDS)}
DIAGNOSTICS_SIZE = len(DIAGNOSTICS_FIELDS)
# (the fields that are timings: the only ones that differ between two runs of one scenario)
DIAGNOSTICS_TIMINGS = (DIAGNOSTICS["tick_s"], DIAGNOSTICS["inputs_s"], DIAGNOSTICS["update_s"])

# Why the fallback engaged: the message's kind (code = index; 0: none). The detail number is the
# port's index in `references.PORT_SIZES` for a non-finite input, the ticks for an over-speed,
# the estimator's divergence reason code for a diverged estimator (`estimator_layout`).
FALLBACK_REASONS = (
    "",
    "non-finite estimated state",
    "non-finite input on port",
    "falling: joint speed",
    "falling: base tilt",
    "bad reference",
    "the highest level failed",
    "priority 1 infeasible",
    "non-finite torques from the solution",
    "state estimator diverged",
)
FALLBACK_ESTIMATOR = 9  # (its detail: the estimator's `DIVERGED_REASONS` code)


def fallback_reason(message: str) -> int:
    """The reason code of a fallback message (6, "the highest level failed", for the solver's
    own messages)."""
    for code, prefix in enumerate(FALLBACK_REASONS):
        if code and code != 6 and message.startswith(prefix):
            return code
    return 6


def reason_text(code: float, detail: float, abort_joint_speed: float = 25.0) -> str:
    """A readable reason from (code, detail) as the diagnostics port carries them."""
    code = int(code)
    if code == 2 and 0 <= int(detail) < len(PORT_SIZES):
        return f"non-finite input on port {list(PORT_SIZES)[int(detail)]!r}"
    if code == FALLBACK_ESTIMATOR:
        why = DIVERGED_REASONS.get(int(detail), f"reason {int(detail)}")
        return f"{FALLBACK_REASONS[code]}: {why}"
    if code == 3:
        return f"falling: joint speed beyond {abort_joint_speed:g} rad/s for {int(detail)} ticks"
    return FALLBACK_REASONS[code] if 0 <= code < len(FALLBACK_REASONS) else f"unknown reason {code}"


def count_qp_failure(status: int, message: str) -> bool:
    """Whether a tick counts as a QP failure (a lower level failed, or the fallback because the
    highest did)."""
    failed = status in (STATUS_FALLBACK, STATUS_SOLVER_HOLD) and "failed" in message
    return status == STATUS_LOWER_LEVEL_FAILED or failed


def diagnostics_metrics(d: np.ndarray, abort_joint_speed: float = 25.0) -> dict:
    """The metrics of the last `diagnostics` sample: speed spikes and the first fallback."""
    out = {"abort_speed_spikes": int(d[DIAGNOSTICS["abort_speed_spikes"]])}
    for name in ("priority1_relaxed_ticks", "solver_hold_ticks", "arm_yield_ticks"):
        out[name] = int(d[DIAGNOSTICS[name]])
    n = int(d[DIAGNOSTICS["fallback_engagements"]])
    if n:
        out["fallback_engagements"] = n
        out["fallback_first_s"] = float(d[DIAGNOSTICS["fallback_first_s"]])
        code = d[DIAGNOSTICS["fallback_first_reason"]]
        detail = d[DIAGNOSTICS["fallback_first_detail"]]
        out["fallback_first_reason"] = reason_text(code, detail, abort_joint_speed)
    return out
