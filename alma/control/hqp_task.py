"""Value types of the hierarchical QP (:mod:`alma.control.hqp`): Task, LevelReport, HQPResult."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Tuple, Union

import numpy as np

__all__ = ["Task", "LevelReport", "HQPResult"]

_EMPTY = np.zeros(0)


def _as_matrix(name: str, label: str, X) -> np.ndarray:
    X = np.ascontiguousarray(X, dtype=float)
    if X.ndim != 2:
        raise ValueError(f"task {name!r}: {label} must be a 2-D array, got shape {X.shape}")
    return X


def _as_vector(name: str, label: str, x, rows: int) -> np.ndarray:
    x = np.ascontiguousarray(x, dtype=float)
    if x.ndim == 0 and rows == 1:
        x = x.reshape(1)
    if x.shape != (rows,):
        raise ValueError(
            f"task {name!r}: {label} must have shape ({rows},) to match its matrix, got {x.shape}"
        )
    return x


def check_finite(name: str, label: str, X: np.ndarray) -> None:
    """Raise a ValueError naming the task if X has NaN/inf entries (cheap when all finite)."""
    if math.isfinite(float(X.sum())):
        return
    bad = ~np.isfinite(X)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(
            f"task {name!r}: {label} contains non-finite values "
            f"({int(bad.sum())} entries, first at index {idx}: {X[idx]!r})"
        )
    raise ValueError(
        f"task {name!r}: {label} has values too large for float64 arithmetic "
        f"(max |entry| = {float(np.abs(X).max()):.3g})"
    )


@dataclass(frozen=True, eq=False)
class Task:
    """One task on ξ = [u̇; λ] ∈ Rⁿ: equalities ``A ξ = b`` and/or inequalities ``C ξ ≤ d``.

    ``weight`` ω > 0 weighs this task against the others *inside its level* (priorities
    between levels are strict): a scalar, or one value per row ordered [rows of A, rows of
    C]. Equality rows contribute ω‖a ξ − b‖², inequality rows ω w² with w the slack.
    Arrays are converted to contiguous float64 and checked (shapes, finiteness) on
    construction; every error names the task.
    """

    name: str
    A: Optional[np.ndarray] = None
    b: Optional[np.ndarray] = None
    C: Optional[np.ndarray] = None
    d: Optional[np.ndarray] = None
    weight: Union[float, np.ndarray] = 1.0
    # derived in __post_init__ (cached so that the solver's inner loop stays cheap)
    sw_eq: Optional[np.ndarray] = field(default=None, init=False, repr=False)  # √ω (A rows)
    sw_ineq: Optional[np.ndarray] = field(default=None, init=False, repr=False)  # √ω (C rows)
    fro2: float = field(default=0.0, init=False, repr=False)  # ‖√ω A‖²_F
    c_norm2: Optional[np.ndarray] = field(default=None, init=False, repr=False)  # ‖C_i‖², per row
    d_scale: Optional[np.ndarray] = field(default=None, init=False, repr=False)  # 1 + |d_i|

    def __post_init__(self):
        set_ = object.__setattr__
        name = self.name
        if not isinstance(name, str):
            raise TypeError(f"task name must be a str, got {type(name).__name__}")
        if (self.A is None) != (self.b is None):
            raise ValueError(f"task {name!r}: A and b must be given together")
        if (self.C is None) != (self.d is None):
            raise ValueError(f"task {name!r}: C and d must be given together")
        if self.A is None and self.C is None:
            raise ValueError(f"task {name!r}: needs equalities (A, b) and/or inequalities (C, d)")
        cols = None
        for lab_m, lab_v in (("A", "b"), ("C", "d")):
            if getattr(self, lab_m) is None:
                continue
            M = _as_matrix(name, lab_m, getattr(self, lab_m))
            v = _as_vector(name, lab_v, getattr(self, lab_v), M.shape[0])
            if cols is not None and M.shape[1] != cols:
                raise ValueError(f"task {name!r}: A has {cols} columns but C has {M.shape[1]}")
            cols = M.shape[1]
            check_finite(name, lab_m, M)
            check_finite(name, lab_v, v)
            set_(self, lab_m, M)
            set_(self, lab_v, v)
        if self.A is None:
            set_(self, "A", np.zeros((0, cols)))
            set_(self, "b", _EMPTY)
        if self.C is None:
            set_(self, "C", np.zeros((0, cols)))
            set_(self, "d", _EMPTY)
        A, C = self.A, self.C
        me, mi = A.shape[0], C.shape[0]
        w = np.asarray(self.weight, dtype=float)
        if w.ndim == 0:
            w = np.full(me + mi, float(w))
        elif w.shape != (me + mi,):
            raise ValueError(
                f"task {name!r}: weight must be a scalar or have shape "
                f"({me + mi},) = rows of A + rows of C, got {w.shape}"
            )
        if not (np.isfinite(w).all() and (w > 0).all()):
            raise ValueError(f"task {name!r}: weights must be finite and > 0, got {w}")
        if np.all(w == 1.0):
            set_(self, "fro2", float(np.dot(A.ravel(), A.ravel())))
        else:
            sw = np.sqrt(w)
            set_(self, "sw_eq", sw[:me])
            set_(self, "sw_ineq", sw[me:])
            set_(self, "fro2", float(w[:me] @ np.einsum("ij,ij->i", A, A)))
        set_(self, "c_norm2", np.einsum("ij,ij->i", C, C))
        set_(self, "d_scale", 1.0 + np.abs(self.d))

    @classmethod
    def prebuilt(
        cls,
        name: str,
        A: np.ndarray,
        b: np.ndarray,
        C: np.ndarray,
        d: np.ndarray,
        weight,
        sw_eq,
        sw_ineq,
        fro2: float,
        c_norm2: np.ndarray,
        d_scale: np.ndarray,
    ) -> "Task":
        """A Task from arrays whose invariants the caller guarantees — float64, C-contiguous,
        matching shapes, finite, ω > 0 with √ω given (None where ω = 1) and the derived
        values computed as in ``__post_init__`` (``c_norm2`` may be None: the solver then
        computes it where it needs it) — with no checks and no copies. For a
        controller that lays the same tasks out in preallocated arrays every tick (the
        solver itself re-checks finiteness of what it computes)."""
        t = object.__new__(cls)
        set_ = object.__setattr__
        for key, value in (
            ("name", name),
            ("A", A),
            ("b", b),
            ("C", C),
            ("d", d),
            ("weight", weight),
            ("sw_eq", sw_eq),
            ("sw_ineq", sw_ineq),
            ("fro2", fro2),
            ("c_norm2", c_norm2),
            ("d_scale", d_scale),
        ):
            set_(t, key, value)
        return t

    @property
    def n(self) -> int:
        """Number of columns (= dim ξ)."""
        return self.A.shape[1]

    def check_finite(self) -> None:
        """Re-check finiteness (arrays may have been modified in place after construction)."""
        for lab in ("A", "b", "C", "d"):
            check_finite(self.name, lab, getattr(self, lab))


class LevelReport:
    """Outcome of one priority level (index 0 = highest priority = the paper's priority 1).

    ``residual`` = ‖A_k ξ − b_k‖ (unweighted) and ``objective`` = ‖√ω(A_k ξ − b_k)‖² +
    ‖√ω w_k‖² are evaluated lazily from the stored error vector ``eq_error`` = A_k ξ − b_k.
    ``slacks`` w_k = max(0, C_k ξ − d_k) (unweighted, stacked over the level's tasks).
    ``status``: "optimal" | "skipped" (nullspace of the levels above is empty) | "empty" |
    "failed"; ``path``: "closed-form" | "ldp" | "qp" | None; ``rank`` = rank of
    √ω A_k Z_{k−1}; ``nullspace_dim`` = columns of Z_k after this level. For a failed level
    residual / slacks are those of the returned ξ (the solution of the levels above).
    """

    __slots__ = (
        "index",
        "task_names",
        "status",
        "path",
        "rank",
        "nullspace_dim",
        "eq_error",
        "slacks",
        "time_s",
        "message",
        "_sa",
        "_sc",
    )

    def __init__(
        self,
        index,
        task_names,
        status,
        path,
        rank,
        nullspace_dim,
        eq_error,
        slacks,
        time_s,
        message="",
        sa=None,
        sc=None,
    ):
        self.index, self.task_names, self.status, self.path = index, task_names, status, path
        self.rank, self.nullspace_dim, self.eq_error, self.slacks = (
            rank,
            nullspace_dim,
            eq_error,
            slacks,
        )
        self.time_s, self.message, self._sa, self._sc = time_s, message, sa, sc

    @property
    def residual(self) -> float:
        e = self.eq_error
        return float(math.sqrt(e @ e)) if e is not None else float("nan")

    @property
    def objective(self) -> float:
        e, w = self.eq_error, self.slacks
        if e is None:
            return float("nan")
        if self._sa is not None:
            e, w = e * self._sa, w * self._sc
        return float(e @ e + w @ w)

    def __repr__(self):
        return (
            f"LevelReport(index={self.index}, tasks={list(self.task_names)}, "
            f"status={self.status!r}, path={self.path!r}, rank={self.rank}, "
            f"nullspace_dim={self.nullspace_dim}, residual={self.residual:.3g}, "
            f"max_slack={float(self.slacks.max()) if self.slacks.size else 0.0:.3g}, "
            f"time={self.time_s * 1e6:.1f}us"
            + (f", message={self.message!r}" if self.message else "")
            + ")"
        )


@dataclass(eq=False)
class HQPResult:
    """``xi`` is always finite: on failure it is the solution of the levels above."""

    xi: np.ndarray
    ok: bool
    levels: Tuple[LevelReport, ...]  # attempted levels, up to and including a failed one
    failed_level: Optional[int]
    message: str
    time_s: float = 0.0
