"""The compiled cascade (`alma._native.hqp_solve`) behind the Python HQP's interface.

`solve_native(levels, n, ...)` takes the same levels as `alma.control.hqp.solve` (a level is a
`Task` or a sequence of Tasks, stacked as `HierarchicalQP._stack` does) and returns an
`HQPResult` of `LevelReport`s, so the HQP's hypothesis suite runs against both. The compiled
cascade is the Goldfarb–Idnani configuration of the Python one (eiquadprog; ε = `reg` on the
nullspace directions, proximal refinement, repeated rows merged).
"""

from __future__ import annotations

from typing import Sequence, Union

import numpy as np

from alma.control.hqp_task import HQPResult, LevelReport, Task
from alma.control.native_model import load_native


def _stack(k: int, level, n: int):
    tasks = (level,) if isinstance(level, Task) else tuple(level)
    for t in tasks:
        if not isinstance(t, Task):
            raise TypeError(f"level {k}: expected Task, got {type(t).__name__}")
        t.check_finite()
    if not tasks:
        return tasks, ("", np.zeros((0, n)), np.zeros(0), np.zeros((0, n)), np.zeros(0), None, None)
    name = "+".join(t.name for t in tasks)
    A = np.concatenate([t.A for t in tasks]) if len(tasks) > 1 else tasks[0].A
    b = np.concatenate([t.b for t in tasks]) if len(tasks) > 1 else tasks[0].b
    C = np.concatenate([t.C for t in tasks]) if len(tasks) > 1 else tasks[0].C
    d = np.concatenate([t.d for t in tasks]) if len(tasks) > 1 else tasks[0].d
    sa = sc = None
    if any(t.sw_eq is not None for t in tasks):
        sa = np.concatenate([np.ones(t.A.shape[0]) if t.sw_eq is None else t.sw_eq for t in tasks])
        sc = np.concatenate(
            [np.ones(t.C.shape[0]) if t.sw_ineq is None else t.sw_ineq for t in tasks]
        )
    arrays = [np.ascontiguousarray(x, dtype=float) for x in (A, b, C, d)]
    return tasks, (name, *arrays, sa, sc)


def solve_native(
    levels: Sequence[Union[Task, Sequence[Task]]],
    n: int,
    *,
    reg: float = 1e-9,
    rank_tol: float = 1e-9,
    feas_tol: float = 1e-8,
    fast_paths: bool = True,
    prox_steps: int = 3,
) -> HQPResult:
    """The cascade in C++ (same conventions and result type as `alma.control.hqp.solve`)."""

    _native = load_native()
    stacked = [_stack(k, lv, n) for k, lv in enumerate(levels)]
    xi, ok, failed, message, time_s, reports = _native.hqp_solve(
        [data for _, data in stacked], n, reg, rank_tol, feas_tol, fast_paths, prox_steps
    )
    out = []
    for k, (status, path, rank, ndim, eq_error, slacks, t, msg) in enumerate(reports):
        tasks, data = stacked[k]
        out.append(
            LevelReport(
                k,
                tuple(t.name for t in tasks),
                status,
                path,
                rank,
                ndim,
                eq_error,
                slacks,
                t,
                msg,
                data[5],
                data[6],
            )
        )
    return HQPResult(xi, bool(ok), tuple(out), failed, message, time_s)
