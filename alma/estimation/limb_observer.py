"""The environment's force on one limb's end, from the momentum residual on that limb's joint rows.

The generalized-momentum observer (De Luca's residual, as in
`alma/manipulation/contact_estimation.py`) restricted to the rows of one limb's joints. With
``M u̇ + h = Sᵀτ + Σ_i J_iᵀλ_i`` and every end-effector Jacobian zero outside the base and its
own limb's joint columns, the rows of limb i's joints hold that limb's contact force alone,
``r_i = J_i,jᵀ λ_i`` (J_i,j: the limb's block, 3 × 3 for a leg's foot force, 6 × 6 for the
arm's gripper wrench [moment; force]). Discretised over the tick Δt (M u̇ ≈ M_{k−1}(u_k −
u_{k−1})/Δt, M and h of the previous tick):

    r_k = (1 − a) r_{k−1} + a [M_{k−1}(u_k − u_{k−1})/Δt + h_{k−1} − Sᵀτ_k],   a = K_O Δt,

a first-order low-pass of bandwidth K_O on the force the environment applies. A free limb's
estimate is ≈ 0 (its own inertia is in M and h); an unmodelled payload shows as its weight.
"""

from __future__ import annotations

import math

import numpy as np


class LimbForceObserver:
    """Per-limb force estimates from the measured state and joint torques.

    ``limb_rows``: limb -> indices of the limb's joints in the generalized velocity u.
    `update` takes one tick's (t, M, h, u, tau_u) -- tau_u the measured joint torques placed in
    u's layout (Sᵀτ) -- and `force(limb, J)` returns the estimated force of the environment on
    the limb's end (world frame, in the rows of J: 3 for a point, 6 for [moment; force]) from the
    limb's residual and its Jacobian J (d × nv) at the current tick. Before two ticks have been
    seen the estimate is zero. `damping` > 0 solves (J_jJ_jᵀ + δ²I) f = J_j r instead of
    J_jᵀ f = r: bounded near a singular limb, exact far from it.
    """

    def __init__(self, limb_rows: dict[str, np.ndarray], gain: float, damping: float = 0.0):
        if not (math.isfinite(gain) and gain > 0.0):
            raise ValueError(f"observer gain must be > 0, got {gain}")
        if not (math.isfinite(damping) and damping >= 0.0):
            raise ValueError(f"observer damping must be >= 0, got {damping}")
        self.gain = float(gain)
        self.damping = float(damping)
        self.limb_rows = {limb: np.asarray(rows, int) for limb, rows in limb_rows.items()}
        self.reset()

    def reset(self) -> None:
        self._t = None
        self._M = self._h = self._u = None
        self.r = {limb: np.zeros(len(rows)) for limb, rows in self.limb_rows.items()}

    @property
    def running(self) -> bool:
        return self._M is not None

    def update(
        self, t: float, M: np.ndarray, h: np.ndarray, u: np.ndarray, tau_u: np.ndarray
    ) -> None:
        """One tick; a repeated (non-advancing) t only refreshes the stored state."""
        if self._t is not None and t > self._t + 1e-9:
            dt = t - self._t
            alpha = min(self.gain * dt, 1.0)
            du = (u - self._u) / dt
            for limb, idx in self.limb_rows.items():
                raw = self._M[limb] @ du + self._h[idx] - tau_u[idx]
                self.r[limb] = (1.0 - alpha) * self.r[limb] + alpha * raw
        elif (
            self._t is not None and t < self._t - 1e-9
        ):  # time went back (a new simulation): restart
            self.reset()
        self._t = float(t)
        self._M = {
            limb: M[idx].copy() for limb, idx in self.limb_rows.items()
        }  # the limbs' rows only
        self._h = np.asarray(h, float).copy()
        self._u = np.asarray(u, float).copy()

    def force(self, limb: str, J: np.ndarray) -> np.ndarray:
        """Estimated force of the environment on `limb`'s end (world frame, J's rows)."""
        J_j = np.asarray(J, float)[:, self.limb_rows[limb]]  # d × n_j
        r = self.r[limb]
        try:
            if self.damping > 0.0:
                f = np.linalg.solve(J_j @ J_j.T + self.damping**2 * np.eye(J_j.shape[0]), J_j @ r)
            else:
                f = np.linalg.solve(J_j.T, r)
        except np.linalg.LinAlgError:
            return np.zeros(J_j.shape[0])
        return f if np.all(np.isfinite(f)) else np.zeros(J_j.shape[0])
