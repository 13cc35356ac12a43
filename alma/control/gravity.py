"""Gravity compensation through the stance contacts (numpy core).

With the robot static, M u̇ + h = Sᵀτ + J_cᵀλ reduces to g = Sᵀτ + J_cᵀλ. The 6 unactuated
rows fix the contact forces: J_c,bᵀ λ = g_b (the minimum-norm λ of this under-determined
system); the actuated rows then give τ = g_j − J_c,jᵀ λ.
"""

from __future__ import annotations

import numpy as np


def contact_gravity_compensation(
    g: np.ndarray, J_c: np.ndarray, n_base: int = 6
) -> tuple[np.ndarray, np.ndarray]:
    """Returns (τ, λ) holding the robot static against gravity.

    g:   (n_u,) generalized gravity forces as they appear in h (i.e. −τ_gravity);
    J_c: (n_s, n_u) stacked contact Jacobians of the stance contacts.
    """
    g = np.asarray(g, float)
    J_c = np.asarray(J_c, float)
    if J_c.shape[0] == 0:
        return g[n_base:].copy(), np.zeros(0)
    lam, *_ = np.linalg.lstsq(J_c[:, :n_base].T, g[:n_base], rcond=None)
    return g[n_base:] - J_c[:, n_base:].T @ lam, lam


def joint_pd(q_j, v_j, q_des, kp, kd) -> np.ndarray:
    """τ = Kp (q* − q) − Kd q̇ (elementwise gains)."""
    return np.asarray(kp) * (np.asarray(q_des) - q_j) - np.asarray(kd) * v_j
