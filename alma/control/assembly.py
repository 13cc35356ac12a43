"""The task hierarchy of one contact structure, laid out in preallocated arrays.

`LevelAssembly` places the active tasks of one priority level (the scenario's `levels`) in
one set of arrays A (m_e × n), b, C (m_i × n), d, writes their constant entries once and,
every tick, lets each task `fill` its own rows in place. The level is then handed to the
solver as one `Task` (a level's tasks are stacked anyway), with per-row weights √ω.
`spans` names which rows belong to which task, so errors are reported per task.

The arrays are reused from tick to tick: the `Task` a `fill` returns is valid until the next
`fill` of the same level.
"""

from __future__ import annotations

import math

import numpy as np

from alma.control.hqp_task import Task
from alma.control.tasks import SPECS, Structure, Tick, View, task_context
from alma.control.wbc_config import TASK_NAMES, Wbc


class LevelAssembly:
    def __init__(self, names: list[str], S: Structure, cfg: Wbc, limb_cols: dict):
        n = S.L.n
        active, me, mi = [], 0, 0
        for name in names:
            spec = SPECS[name]
            rows_e, rows_i = spec.rows(S, limb_cols)
            if rows_e or rows_i:
                active.append((spec, rows_e, rows_i))
        self.names = tuple(spec.name for spec, _, _ in active)
        me = sum(e for _, e, _ in active)
        mi = sum(i for _, _, i in active)
        self.A, self.b = np.zeros((me, n)), np.zeros(me)
        self.C, self.d = np.zeros((mi, n)), np.zeros(mi)
        self.spans: dict[str, tuple[slice, slice]] = {}
        self._fills = []
        w_eq, w_in = np.ones(me), np.ones(mi)
        ie = ii = 0
        for spec, rows_e, rows_i in active:
            se, si = slice(ie, ie + rows_e), slice(ii, ii + rows_i)
            ctx = task_context(spec.name, S, cfg, limb_cols, rows_e + rows_i)
            view = View(self.A[se], self.b[se], self.C[si], self.d[si])
            if spec.init is not None:
                spec.init(view, S, ctx)
            self._fills.append((spec.fill, view, ctx))
            self.spans[spec.name] = (se, si)
            w_eq[se] = w_in[si] = ctx.gains.weight
            ie, ii = ie + rows_e, ii + rows_i
        if not (np.all(w_eq > 0) and np.all(w_in > 0)):
            raise ValueError(f"levels: task weights must be > 0 (level {list(self.names)})")
        self.name = "+".join(self.names)
        weights = np.concatenate([w_eq, w_in])
        self._weight = 1.0 if np.all(weights == 1.0) else weights
        unit = np.all(weights == 1.0)
        self._sw_eq = None if unit else np.sqrt(w_eq)
        self._sw_in = None if unit else np.sqrt(w_in)
        self._w_eq = None if unit else w_eq
        # per-task error bookkeeping: the tasks with equality rows, their first rows, their index
        eq_tasks = [(nm, se) for nm, (se, _) in self.spans.items() if se.stop > se.start]
        self._eq_starts = np.array([se.start for _, se in eq_tasks], dtype=np.intp)
        self._eq_index = np.array([TASK_NAMES.index(nm) for nm, _ in eq_tasks], dtype=np.intp)
        self._in_tasks = [
            (TASK_NAMES.index(nm), si) for nm, (_, si) in self.spans.items() if si.stop > si.start
        ]

    @property
    def empty(self) -> bool:
        return not self.names

    def fill(self, tick: Tick) -> Task:
        """Write this tick's rows and return the level as one Task (ValueError names a task
        whose rows came out non-finite, e.g. from a NaN reference)."""
        for fill, view, ctx in self._fills:
            fill(view, tick, ctx)
        A, b, C, d = self.A, self.b, self.C, self.d
        if not math.isfinite(float(A.sum() + b.sum() + C.sum() + d.sum())):
            self._raise_non_finite()
        if self._w_eq is None:
            a = A.ravel()
            fro2 = float(a @ a)
        else:
            fro2 = float(self._w_eq @ np.einsum("ij,ij->i", A, A))
        d_scale = np.abs(d)
        d_scale += 1.0
        return Task.prebuilt(
            self.name, A, b, C, d, self._weight, self._sw_eq, self._sw_in, fro2, None, d_scale
        )

    def _raise_non_finite(self):
        for name, (se, si) in self.spans.items():
            for label, X in (
                ("A", self.A[se]),
                ("b", self.b[se]),
                ("C", self.C[si]),
                ("d", self.d[si]),
            ):
                if not np.all(np.isfinite(X)):
                    raise ValueError(f"task {name!r}: {label} contains non-finite values")
        raise ValueError(f"level {self.name!r}: values too large for float64 arithmetic")

    def row_owner(self, row: int, equality: bool) -> tuple[str, int]:
        """The task that owns the level's equality (or inequality) row, and its row in it."""
        k = 0 if equality else 1
        for name, spans in self.spans.items():
            s = spans[k]
            if s.start <= row < s.stop:
                return name, row - s.start
        raise IndexError(f"level {self.name!r} has no row {row}")

    def errors(self, xi: np.ndarray, out: np.ndarray) -> None:
        """Per task into `out` (indexed like TASK_NAMES): ‖A ξ − b‖ over its rows, or its worst
        inequality violation max(C ξ − d, 0) when larger."""
        if self._eq_starts.size:
            r = self.A @ xi - self.b
            out[self._eq_index] = np.sqrt(np.add.reduceat(r * r, self._eq_starts))
        if self._in_tasks:
            r = self.C @ xi - self.d
            for i, si in self._in_tasks:
                out[i] = max(out[i], float(r[si].max()))


def assemble(
    levels: list[list[str]], S: Structure, cfg: Wbc, limb_cols: dict
) -> list[LevelAssembly]:
    """The non-empty levels of the hierarchy for one structure, highest priority first."""
    out = [LevelAssembly(names, S, cfg, limb_cols) for names in levels]
    return [lv for lv in out if not lv.empty]
