"""Dense active-set QP back-ends for the hierarchical solver (:mod:`alma.control.hqp`).

Every back-end solves the same *internal* problem form::

    minimise   ½ xᵀ H x + fᵀ x      subject to   G x ≤ h

with ``H`` symmetric positive definite (semi-definite if the back-end says it copes, below)
and ``G`` of shape (m, n), m ≥ 1. A back-end is a plain callable
``backend(H, f, G, h) -> (x, status)`` returning ``(x, None)`` on success and
``(None, "message")`` on any failure; it never raises for a numerical failure (the caller
re-verifies every point it gets). Arrays are passed C-contiguous float64 and must not be
modified. Optional attributes: ``ldp(G, h)`` for the least-distance case H = I, f = 0;
``pd(H, f, G, h)`` for a well-conditioned H ≻ 0; ``needs_pd = False`` if a singular H is
fine (the caller then adds no regularisation); ``merge_duplicates = False`` if repeated
constraint rows are harmless (default True: the caller merges them first).

* ``"quadprog"`` — Goldfarb–Idnani dual active set (``quadprog.solve_qp``; it minimises
  ½xᵀGx − aᵀx s.t. Cᵀx ≥ b, so we pass a = −f, C = −Gᵀ, b = −h). Requires H ≻ 0; raises
  ValueError for "constraints are inconsistent" / "G is not positive definite".
  The same algorithm ALMA uses on the robot (QuadProg++). It has no iteration limit and
  can loop forever on degenerate data (quadprog issues #32/#37; reproduced here with
  repeated constraint rows), so the hierarchy merges exactly repeated rows before calling
  it (``merge_duplicates``); other degenerate inputs remain a (rare) hang risk.
* ``"daqp"`` — DAQP dual active set (Arnström et al. 2022): ``daqp.solve(H, f, A, bupper,
  blower, sense)`` with blower = −1e30 (DAQP's infinity), sense = 0 (inequality).
  Exit flag 1 = optimal; < 0 are failures (−1 infeasible, −2 cycling, −3 unbounded,
  −4 iteration limit, −5 non-convex, −6 over-determined initial active set).
  DAQP's default primal tolerance (1e-6) is loose for a cascade that carries optimal
  slacks down the hierarchy, so :data:`DAQP_PRIMAL_TOL` tightens it; general level QPs
  use DAQP's proximal-point mode (see :func:`solve_daqp`).
"""

from __future__ import annotations

from typing import Callable, Optional, Tuple, Union

import numpy as np

try:  # both are hard dependencies of the project; import lazily-tolerant for clarity
    import quadprog as _quadprog
except ImportError:  # pragma: no cover - environment problem
    _quadprog = None
try:
    import daqp as _daqp
except ImportError:  # pragma: no cover - environment problem
    _daqp = None

__all__ = [
    "QPBackend",
    "solve_quadprog",
    "solve_daqp",
    "BACKENDS",
    "get_backend",
    "DAQP_PRIMAL_TOL",
]

#: ``backend(H, f, G, h) -> (x or None, None or failure message)``
QPBackend = Callable[
    [np.ndarray, np.ndarray, np.ndarray, np.ndarray], Tuple[Optional[np.ndarray], Optional[str]]
]

#: Primal feasibility tolerance handed to DAQP (its default is 1e-6).
DAQP_PRIMAL_TOL = 1e-9
#: Relative proximal weight ε' of DAQP's proximal-point mode (see ``solve_daqp``).
DAQP_EPS_PROX = 1e-4
#: Proximal-iteration stopping tolerance handed to DAQP (its default is 1e-6).
DAQP_ETA_PROX = 1e-12
_EYE = {}
#: (relative eps_prox, settings) of the successive DAQP attempts in :func:`solve_daqp`
_DAQP_ATTEMPTS = (
    (DAQP_EPS_PROX, {"primal_tol": DAQP_PRIMAL_TOL, "eta_prox": DAQP_ETA_PROX}),
    (DAQP_EPS_PROX, {}),
    (100 * DAQP_EPS_PROX, {}),
)
_DAQP_INF = 1e30
_DAQP_BUFS = {}
_DAQP_EXIT = {
    2: "soft optimal",
    1: "optimal",
    -1: "infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration limit",
    -5: "non-convex",
    -6: "over-determined initial active set",
    -7: "time limit",
}


def solve_quadprog(H: np.ndarray, f: np.ndarray, G: np.ndarray, h: np.ndarray):
    """Goldfarb–Idnani via ``quadprog.solve_qp`` (min ½xᵀHx + fᵀx s.t. Gx ≤ h)."""
    if _quadprog is None:  # pragma: no cover
        return None, "quadprog is not installed"
    try:
        x = _quadprog.solve_qp(H, -f, -G.T, -h, 0)[0]
    except ValueError as exc:  # "constraints are inconsistent", "G is not positive definite"
        return None, f"quadprog: {exc}"
    return x, None


def _daqp_buffers(m: int):
    bufs = _DAQP_BUFS.get(m)
    if bufs is None:  # DAQP does not modify blower / sense: share them between calls
        bufs = _DAQP_BUFS[m] = (np.full(m, -_DAQP_INF), np.zeros(m, dtype=np.intc))
    return bufs


def _daqp_message(flags) -> str:
    return "daqp: exit flag " + ", ".join(f"{fl} ({_DAQP_EXIT.get(fl, 'unknown')})" for fl in flags)


def solve_daqp(H: np.ndarray, f: np.ndarray, G: np.ndarray, h: np.ndarray):
    """DAQP via ``daqp.solve`` (min ½xᵀHx + fᵀx s.t. Gx ≤ h), proximal-point mode.

    The level QPs have singular H (directions the level's objective does not see), which
    DAQP's proximal-point iterations (``eps_prox`` > 0) handle exactly: a sequence of
    well-conditioned QPs with H + ε'I(x − x_k) converging to a solution for H. (Feeding
    DAQP an ε-regularised H instead gives G R⁻¹ entries ~ε^(-1/2), false "infeasible"
    verdicts and loose feasibility.) On a failed attempt the next, looser one is tried;
    the caller re-verifies feasibility, so a loose answer is never accepted unchecked.
    """
    if _daqp is None:  # pragma: no cover
        return None, "daqp is not installed"
    lo, sense = _daqp_buffers(h.shape[0])
    scale = max(1.0, float(np.trace(H)) / H.shape[0])
    flags = []
    # tight first; then DAQP's default primal tolerance; then a stronger proximal weight
    for eps, kw in _DAQP_ATTEMPTS:
        # daqp.solve takes raw pointers of its memoryviews: inputs must be C-contiguous.
        x, _fval, flag, _info = _daqp.solve(H, f, G, h, lo, sense, eps_prox=eps * scale, **kw)
        if flag == 1:
            return x, None
        flags.append(flag)
    return None, _daqp_message(flags)


def solve_daqp_ldp(G: np.ndarray, h: np.ndarray):
    """Least-distance problem min ½‖x‖² s.t. Gx ≤ h (H = I: well conditioned, plain DAQP)."""
    if _daqp is None:  # pragma: no cover
        return None, "daqp is not installed"
    n = G.shape[1]
    I, zero = _daqp_eye(n)
    lo, sense = _daqp_buffers(h.shape[0])
    x, _fval, flag, _info = _daqp.solve(I, zero, G, h, lo, sense, primal_tol=DAQP_PRIMAL_TOL)
    return (x, None) if flag == 1 else (None, _daqp_message((flag,)))


def _daqp_eye(n: int):
    e = _EYE.get(n)
    if e is None:
        e = _EYE[n] = (np.eye(n), np.zeros(n))
    return e


def solve_quadprog_ldp(G: np.ndarray, h: np.ndarray):
    """Least-distance problem min ½‖x‖² s.t. Gx ≤ h with quadprog."""
    I, zero = _daqp_eye(G.shape[1])
    return solve_quadprog(I, zero, G, h)


def solve_daqp_pd(H: np.ndarray, f: np.ndarray, G: np.ndarray, h: np.ndarray):
    """Plain DAQP for a well-conditioned H ≻ 0 (falls back to the proximal mode)."""
    if _daqp is None:  # pragma: no cover
        return None, "daqp is not installed"
    lo, sense = _daqp_buffers(h.shape[0])
    x, _fval, flag, _info = _daqp.solve(H, f, G, h, lo, sense, primal_tol=DAQP_PRIMAL_TOL)
    if flag == 1:
        return x, None
    x, msg = solve_daqp(H, f, G, h)
    if x is not None or not np.all(h >= 0.0):
        return x, msg
    # DAQP can call a feasible problem infeasible when many rows are active at x = 0 with
    # margins ~1e-10 (a level deep in the hierarchy, seen in `pace`). x = 0 is feasible here
    # (h ≥ 0), so the verdict is wrong: Goldfarb–Idnani decides instead (H ≻ 0), counted.
    x2, msg2 = solve_quadprog(H, f, *_unique_rows(G, h))
    if x2 is None:
        return None, f"{msg}; quadprog: {msg2}"
    RESCUES["quadprog"] += 1
    return x2, None


#: How often quadprog has solved a level QP that DAQP wrongly called infeasible (this process).
RESCUES = {"quadprog": 0}


def _unique_rows(G: np.ndarray, h: np.ndarray):
    """Exactly repeated rows merged, keeping the tightest bound (quadprog may cycle on them)."""
    Gu, inv = np.unique(G, axis=0, return_inverse=True)
    if Gu.shape[0] == G.shape[0]:
        return G, h
    hu = np.full(Gu.shape[0], np.inf)
    np.minimum.at(hu, inv.reshape(-1), h)
    return Gu, hu


solve_daqp.ldp = solve_daqp_ldp
solve_daqp.pd = solve_daqp_pd
solve_daqp.needs_pd = False  # proximal mode: H may be singular (PSD), no ε needed
solve_daqp.merge_duplicates = False  # DAQP has iteration limits / cycling detection
solve_quadprog.merge_duplicates = True  # quadprog can loop forever on repeated rows
solve_quadprog.ldp = solve_quadprog_ldp

BACKENDS = {"quadprog": solve_quadprog, "daqp": solve_daqp}


def get_backend(solver: Union[str, QPBackend]) -> QPBackend:
    """Resolve ``"quadprog"`` / ``"daqp"`` (or pass through a callable back-end)."""
    if callable(solver):
        return solver
    try:
        return BACKENDS[solver]
    except KeyError:
        raise ValueError(
            f"unknown QP solver {solver!r}; choose one of {sorted(BACKENDS)} "
            "or pass a callable backend(H, f, G, h) -> (x, status)"
        ) from None
