"""Piecewise quintic splines for the COM planner (plain numpy; Drake export on request).

Every segment ``k`` covers ``[t_k, t_k+1]`` (duration ``T_k``) and holds, per axis, a quintic in the
*normalised* local time ``s = (t - t_k) / T_k`` in [0, 1]::

    p(s) = sum_j c_j s^j,   dp/dt = p'(s) / T_k,   d2p/dt2 = p''(s) / T_k^2

so every coefficient has the unit of a position (well scaled whatever the segment duration).
A segment is uniquely defined by the (p, v, a) states at its two ends (quintic Hermite
interpolation, :data:`HERMITE5`): a spline whose segments share their knot states is C2 by
construction, which is how :mod:`alma.planning.com_planner` parameterises the COM trajectory.
"""

from __future__ import annotations

import bisect
from functools import lru_cache

import numpy as np
from pydrake.polynomial import Polynomial
from pydrake.trajectories import PiecewisePolynomial

# Columns: monomial coefficients (s^0..s^5) of the quintic Hermite basis functions multiplying
# (p0, v0 T, a0 T^2, p1, v1 T, a1 T^2). Exact binary fractions: c = HERMITE5 @ knot_vector.
HERMITE5 = np.array(
    [
        # p0     v0T    a0T2   p1     v1T    a1T2
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],  # s^0
        [0.0, 1.0, 0.0, 0.0, 0.0, 0.0],  # s^1
        [0.0, 0.0, 0.5, 0.0, 0.0, 0.0],  # s^2
        [-10.0, -6.0, -1.5, 10.0, -4.0, 0.5],  # s^3
        [15.0, 8.0, 1.5, -15.0, 7.0, -1.0],  # s^4
        [-6.0, -3.0, -0.5, 6.0, -3.0, 0.5],  # s^5
    ]
)
_POW = np.arange(6)
_D1 = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
_D2 = np.array([0.0, 0.0, 2.0, 6.0, 12.0, 20.0])


def monomials(s, order: int = 0) -> np.ndarray:
    """Rows d^order/ds^order [1, s, ..., s^5] at the (N,) normalised times ``s`` -> (N, 6)."""
    s = np.atleast_1d(np.asarray(s, dtype=float))[:, None]
    if order == 0:
        return s**_POW
    if order == 1:
        return _D1 * s ** np.maximum(_POW - 1, 0)
    if order == 2:
        return _D2 * s ** np.maximum(_POW - 2, 0)
    raise ValueError("order must be 0, 1 or 2")


def hermite_weights(s, T) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weights (N, 6) of the knot states (p0, v0, a0, p1, v1, a1) giving p, v, a at ``s``.

    ``T`` is the segment duration, scalar or (N,). ``p(s) = W0 @ [p0, v0, a0, p1, v1, a1]`` etc.
    """
    s = np.atleast_1d(np.asarray(s, dtype=float))
    T = np.broadcast_to(np.asarray(T, dtype=float), s.shape)[:, None]
    scale = np.concatenate([np.ones_like(T), T, T * T] * 2, axis=1)  # (N, 6)
    w0 = (monomials(s, 0) @ HERMITE5) * scale
    w1 = (monomials(s, 1) @ HERMITE5) * scale / T
    w2 = (monomials(s, 2) @ HERMITE5) * scale / (T * T)
    return w0, w1, w2


def hermite_coefficients(knots: np.ndarray, durations: np.ndarray) -> np.ndarray:
    """Normalised coefficients (K-1, n_axes, 6) from knot states (K, n_axes, 3) = (p, v, a)."""
    knots = np.asarray(knots, dtype=float)
    T = np.asarray(durations, dtype=float)[:, None, None]
    k0, k1 = knots[:-1], knots[1:]
    vec = np.concatenate(
        [
            k0[..., :1],
            k0[..., 1:2] * T,
            k0[..., 2:3] * T * T,
            k1[..., :1],
            k1[..., 1:2] * T,
            k1[..., 2:3] * T * T,
        ],
        axis=-1,
    )
    return np.einsum("ij,saj->sai", HERMITE5, vec)


@lru_cache(maxsize=8)
def gauss_legendre01(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, 1] (exact for degree <= 2 n - 1); read-only."""
    x, w = np.polynomial.legendre.leggauss(n)
    x, w = 0.5 * (x + 1.0), 0.5 * w
    x.flags.writeable = w.flags.writeable = False
    return x, w


class QuinticSpline:
    """Piecewise quintic, C2 if built from shared knot states; evaluation clamps to the range.

    ``breaks`` (K+1,) increasing absolute times [s]; ``coefficients`` (K, n_axes, 6) normalised
    (see the module docstring). Outside ``[breaks[0], breaks[-1]]`` the value, velocity and
    acceleration of the nearest end are returned (finite, but not an extrapolation).
    """

    def __init__(self, breaks, coefficients):
        self.breaks = np.asarray(breaks, dtype=float)
        self.coefficients = np.asarray(coefficients, dtype=float)
        if self.breaks.ndim != 1 or len(self.breaks) != len(self.coefficients) + 1:
            raise ValueError("need len(breaks) == number of segments + 1")
        self.durations = np.diff(self.breaks)
        self._breaks = self.breaks.tolist()  # (the scalar path's bisection)
        if np.any(self.durations <= 0.0):
            raise ValueError("breaks must be strictly increasing")

    @property
    def start_time(self) -> float:
        return float(self.breaks[0])

    @property
    def end_time(self) -> float:
        return float(self.breaks[-1])

    def segment_index(self, t) -> np.ndarray:
        """Index of the segment holding each t (right-continuous at breaks, clamped)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return np.clip(
            np.searchsorted(self.breaks, t, side="right") - 1, 0, len(self.durations) - 1
        )

    def _locate(self, t: float) -> tuple[int, np.ndarray, float]:
        """Segment k, its duration (1,) and the normalised time s of a scalar t, clamped: the
        same floating-point operations as the vectorised path, without its array overhead."""
        b = self._breaks
        t = min(max(float(t), b[0]), b[-1])
        k = min(max(bisect.bisect_right(b, t) - 1, 0), len(b) - 2)
        T = self.durations[k : k + 1]
        return k, T, min(max((t - b[k]) / float(T[0]), 0.0), 1.0)

    def evaluate(self, t, order: int = 0) -> np.ndarray:
        """d^order/dt^order of the spline at t: (n_axes,) for a scalar t, else (N, n_axes)."""
        scalar = np.ndim(t) == 0
        if scalar:
            k, T, s = self._locate(t)
            out = np.einsum("ni,nai->na", monomials(s, order), self.coefficients[k : k + 1])
            return (out / (T**order)[:, None])[0]
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), self.breaks[0], self.breaks[-1])
        k = self.segment_index(t)
        T = self.durations[k]
        s = np.clip((t - self.breaks[k]) / T, 0.0, 1.0)
        out = np.einsum("ni,nai->na", monomials(s, order), self.coefficients[k])
        out = out / (T**order)[:, None]
        return out[0] if scalar else out

    def evaluate_all(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p, v, a) at a scalar t, each (n_axes,): `evaluate(t, 0..2)` bit for bit."""
        k, T, s = self._locate(t)
        c = self.coefficients[k : k + 1]
        return tuple(
            (np.einsum("ni,nai->na", monomials(s, d), c) / (T**d)[:, None])[0] for d in range(3)
        )

    def states(self, t) -> np.ndarray:
        """(p, v, a) at the (N,) times t in one pass: (N, n_axes, 3), clamped like evaluate."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), self.breaks[0], self.breaks[-1])
        k = self.segment_index(t)
        T = self.durations[k][:, None]
        s = np.clip((t - self.breaks[k]) / T[:, 0], 0.0, 1.0)
        m = np.stack([monomials(s, d) / T**d for d in range(3)], axis=-1)  # (N, 6, 3)
        return np.einsum("nid,nai->nad", m, self.coefficients[k])

    def to_piecewise_polynomial(self):
        """The same spline as a Drake ``PiecewisePolynomial`` (n_axes x 1, local-time coeffs)."""
        mats = []
        for c, T in zip(self.coefficients, self.durations):
            local = c / (T**_POW)  # coefficients of (t - t_k)^j
            mats.append(
                np.array([[Polynomial(np.ascontiguousarray(row))] for row in local], dtype=object)
            )
        return PiecewisePolynomial(mats, list(self.breaks))
