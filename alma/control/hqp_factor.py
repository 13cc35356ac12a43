"""The factorisation of one level of the hierarchical QP (:mod:`alma.control.hqp`).

A column-pivoted QR of (√ω A_k Z)ᵀ (LAPACK dgeqp3 through scipy) gives the level's rank, the
minimum-norm least-squares step, an orthonormal basis of its nullspace, and the task-space
coordinates the full QP uses. See the solver's module docstring for the conventions.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack as _lapack

_dgeqp3, _dorgqr, _dtrtrs, _dgels = (_lapack.dgeqp3, _lapack.dorgqr, _lapack.dtrtrs, _lapack.dgels)
_TRIU = {}


def _triu_mask(rows: int, cols: int) -> np.ndarray:
    m = _TRIU.get((rows, cols))
    if m is None:
        m = _TRIU[(rows, cols)] = np.triu(np.ones((rows, cols)))
    return m


class LevelFactor:
    """Pivoted QR of Mwᵀ (Mwᵀ P = Q R): rank, minimum-norm least-squares z of Mw z ≈ ew,
    orthonormal nullspace basis N = Q[:, rank:] (None ≡ identity when rank = 0; possibly 0
    columns), and the *task-space* coordinates used by the full QP: with z = T v + N t,
    ‖Mw z − ew‖² = ‖v − c‖² + const, i.e. T = Q1 K⁻¹ whitens the equality part.
    K = R11ᵀ if the rows are independent (rank = rows), else the R of a QR of R1ᵀ."""

    __slots__ = ("rank", "z", "N", "Q1", "U", "trans", "c")

    def __init__(self, Mw: np.ndarray, ew: np.ndarray, tol: float, nullspace: bool = True):
        me, r = Mw.shape
        qr, jpvt, tau, _, info = _dgeqp3(Mw.T)
        if info != 0:
            raise np.linalg.LinAlgError(f"dgeqp3 failed (info={info})")
        dg = np.abs(qr.diagonal())  # non-increasing (column pivoting)
        rank = dg.shape[0] if dg[-1] > tol else int(np.count_nonzero(dg > tol))
        self.rank = rank
        if rank == 0:
            self.z, self.N = np.zeros(r), None
            return
        if not nullspace:  # only Q1 (the range): the last level needs no nullspace basis
            a = qr[:, :rank]
            tau = tau[:rank]
        elif me < r:
            a = np.zeros((r, r), order="F")
            a[:, :me] = qr
        else:
            a = qr[:, :r]
        Q, _, info = _dorgqr(a, tau)
        ep = ew[jpvt - 1]
        if rank == me:  # independent rows: R11ᵀ y = ep (triangular); v = R11ᵀ y, c = ep
            y, info = _dtrtrs(qr[:me, :me], ep, trans=1)
            self.U, self.trans, self.c = qr[:me, :me], 0, ep
        else:  # conflicting rows: least squares with R1ᵀ (me × rank) = Q̃ R̃
            lqr, y, info = _dgels((qr[:rank] * _triu_mask(rank, me)).T, ep)
            y = y[:rank]
            U = lqr[:rank, :rank] * _triu_mask(rank, rank)
            self.U, self.trans, self.c = U, 1, U @ y
        self.Q1 = Q[:, :rank]
        self.z, self.N = self.Q1 @ y, (Q[:, rank:] if nullspace else None)

    def T(self) -> np.ndarray:
        """T = Q1 K⁻¹ (r × rank), from one triangular solve."""
        X, info = _dtrtrs(self.U, np.ascontiguousarray(self.Q1.T), trans=self.trans)
        return X.T
