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


def momentum_observer_step(
    r, M_prev, h_prev, u_prev, u, tau_gen, alpha: float, dt: float
) -> np.ndarray:
    """One tick of the discrete momentum observer on some rows of the dynamics (M_prev, h_prev,
    tau_gen = Sᵀτ_m: those rows; the module docstring): every estimator's one implementation."""
    raw = M_prev @ ((u - u_prev) / dt) + h_prev - tau_gen
    return (1.0 - alpha) * r + alpha * raw


def observer_state_fields(n_rows: int, nv: int) -> tuple[tuple[str, int], ...]:
    """The observer's memory, flat (the WBC's `observer_*` fields): running, t, the rows of the
    previous tick's M (row-major), its h and u, the residual r."""
    return (("running", 1), ("t", 1), ("M", n_rows * nv), ("h", nv), ("u", nv), ("r", n_rows))


def observer_update(
    s: dict, rows: np.ndarray, groups, gain: float, t: float, M, h, u, tau_u
) -> None:
    """One tick of the observer over its state views `s` (`observer_state_fields`; "M" shaped
    (len(rows), nv)), in place. `groups`: the slices of `rows` filtered together (one per limb).
    A repeated (non-advancing) t only refreshes the stored state; a t that went back (a new
    simulation) restarts the residual."""
    running = s["running"][0] != 0.0
    t_prev = s["t"][0]
    if running and t > t_prev + 1e-9:
        dt = t - t_prev
        alpha = min(gain * dt, 1.0)
        M_prev, h_prev, u_prev, r = s["M"], s["h"], s["u"], s["r"]
        for g in groups:
            idx = rows[g]
            r[g] = momentum_observer_step(
                r[g], M_prev[g], h_prev[idx], u_prev, u, tau_u[idx], alpha, dt
            )
    elif running and t < t_prev - 1e-9:
        s["r"][:] = 0.0
    s["running"][0] = 1.0
    s["t"][0] = float(t)
    s["M"][:] = M[rows]
    s["h"][:] = h
    s["u"][:] = u


def observer_force(r: np.ndarray, J: np.ndarray, rows: np.ndarray, damping: float) -> np.ndarray:
    """The environment's force on a limb's end (J's rows, world frame) from its residual r:
    J_jᵀ f = r, or (J_jJ_jᵀ + δ²I) f = J_j r with damping δ > 0; zero when singular."""
    J_j = np.asarray(J, float)[:, rows]  # d × n_j
    try:
        if damping > 0.0:
            f = np.linalg.solve(J_j @ J_j.T + damping**2 * np.eye(J_j.shape[0]), J_j @ r)
        else:
            f = np.linalg.solve(J_j.T, r)
    except np.linalg.LinAlgError:
        return np.zeros(J_j.shape[0])
    return f if np.all(np.isfinite(f)) else np.zeros(J_j.shape[0])


class LimbForceObserver:
    """Per-limb force estimates from the measured state and joint torques.

    ``limb_rows``: limb -> indices of the limb's joints in the generalized velocity u.
    `update` takes one tick's (t, M, h, u, tau_u) -- tau_u the measured joint torques placed in
    u's layout (Sᵀτ) -- and `force(limb, J)` returns the estimated force of the environment on
    the limb's end (world frame, in the rows of J: 3 for a point, 6 for [moment; force]) from the
    limb's residual and its Jacobian J (d × nv) at the current tick. Before two ticks have been
    seen the estimate is zero. `damping` > 0 solves (J_jJ_jᵀ + δ²I) f = J_j r instead of
    J_jᵀ f = r: bounded near a singular limb, exact far from it. Its whole state is the flat
    vector `state` (`observer_state_fields`; `state_views` names it): a LeafSystem can keep it in
    its Context and call `observer_update` on views of it.
    """

    def __init__(self, limb_rows: dict[str, np.ndarray], gain: float, damping: float = 0.0):
        if not (math.isfinite(gain) and gain > 0.0):
            raise ValueError(f"observer gain must be > 0, got {gain}")
        if not (math.isfinite(damping) and damping >= 0.0):
            raise ValueError(f"observer damping must be >= 0, got {damping}")
        self.gain = float(gain)
        self.damping = float(damping)
        self.limb_rows = {limb: np.asarray(rows, int) for limb, rows in limb_rows.items()}
        rows = list(self.limb_rows.values())
        self.rows = np.concatenate(rows) if rows else np.zeros(0, int)
        self.groups, o = {}, 0
        for limb, rows in self.limb_rows.items():
            self.groups[limb], o = slice(o, o + len(rows)), o + len(rows)
        self._nv: int | None = None
        self.state = np.zeros(0)

    def state_views(self, state: np.ndarray, nv: int) -> dict[str, np.ndarray]:
        views, o = {}, 0
        for name, n in observer_state_fields(len(self.rows), nv):
            views[name], o = state[o : o + n], o + n
        views["M"] = views["M"].reshape(len(self.rows), nv)
        return views

    def reset(self) -> None:
        if self._nv is not None:
            self.state[:] = 0.0

    @property
    def running(self) -> bool:
        return self._nv is not None and self.state[0] != 0.0

    @property
    def r(self) -> dict[str, np.ndarray]:
        r = self.state[-len(self.rows) :] if self._nv is not None else np.zeros(len(self.rows))
        return {limb: r[g] for limb, g in self.groups.items()}

    def update(
        self, t: float, M: np.ndarray, h: np.ndarray, u: np.ndarray, tau_u: np.ndarray
    ) -> None:
        """One tick; a repeated (non-advancing) t only refreshes the stored state."""
        if self._nv is None:
            self._nv = len(u)
            fields = observer_state_fields(len(self.rows), self._nv)
            self.state = np.zeros(sum(n for _, n in fields))
            self._views = self.state_views(self.state, self._nv)
        observer_update(self._views, self.rows, self.groups.values(), self.gain, t, M, h, u, tau_u)

    def force(self, limb: str, J: np.ndarray) -> np.ndarray:
        """Estimated force of the environment on `limb`'s end (world frame, J's rows)."""
        return observer_force(self.r[limb], J, self.limb_rows[limb], self.damping)
