"""Identification of an unmodelled gripper payload, and its gravity wrench for the controller.

A load the controller's model does not know (a tool, a box, a sensor) pulls the arm down; the
operational-space PD of the gripper task sees it only as an error, which on a light wrist
can grow until the arm flails. The arm's momentum residual (`limb_observer`) estimates the
environment's wrench on the gripper, w = [n; f] at G in W. A payload of mass m whose COM is at
c in the gripper frame G exerts its weight there,

    f = m g,   n = p × f,   p = R_WG c,   g = (0, 0, −9.81),

so m̂ = −f_z/9.81 and, with A = −[f]_× R_WG, n = A c: the moment is linear in c. Both are
identified by exponential averaging (time constant τ_c): m̂ low-passed and clipped to
[0, m_max]; ĉ from the averaged normal equations (N + εI) c = b, N = ⟨AᵀA⟩, b = ⟨Aᵀn⟩ (the
component along gravity, unobservable at one orientation, stays at 0; ε = (0.5 kg · g)²
keeps ĉ near 0 for a light or absent payload, whose moment is mostly noise), clipped to |c| ≤ c_max.

The controller then models the payload as a point mass m̂ at p = p_G + R_WG ĉ, rigidly on the
gripper: with its Jacobian J_p = J_G,v − [r]_× J_G,ω (r = R_WG ĉ) and bias J̇_p u = a_G + α × r +
ω × (ω × r) ([α; a] = J̇_G u),

    M ← M + m̂ J_pᵀJ_p,   h ← h + m̂ J_pᵀ(J̇_p u − g),

so balance (the base rows) and the arm's torques carry its weight, and the gripper task's
accelerations move its inertia (the weight alone, with the payload's inertia missing from M,
leaves the gripper PD too soft for the load and the arm oscillates). Identification runs only while the gripper is in motion mode
(a commanded contact wrench is not a payload) and only until `until_s` (then ŵ is held): a
gripper that later holds a handle or is pulled by a human is not mistaken for a payload, and a
rigid contact cannot feed the estimate back into itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

GRAVITY = 9.81
C_PRIOR = (0.5 * GRAVITY) ** 2  # N²: the curvature of a 0.5 kg payload's moment in c


def payload_wrench(mass: float, c_G: np.ndarray, R_WG: np.ndarray) -> np.ndarray:
    """ŵ = [n; f] (6,) at G in W: the weight of `mass` at c_G (gripper frame)."""
    f = np.array([0.0, 0.0, -GRAVITY * mass])
    return np.concatenate([np.cross(R_WG @ c_G, f), f])


def moment_regressor(f_W: np.ndarray, R_WG: np.ndarray) -> np.ndarray:
    """A with n = A c for a force f at the point p = R_WG c: A = −[f]_× R_WG."""
    fx, fy, fz = f_W
    skew = np.array([[0.0, -fz, fy], [fz, 0.0, -fx], [-fy, fx, 0.0]])
    return -skew @ R_WG


def point_mass_terms(
    J_G: np.ndarray, Jdu_G: np.ndarray, V_WG: np.ndarray, R_WG: np.ndarray, c_G: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(J_p (3 × nv), J̇_p u (3,)) of the point at c_G in the gripper frame, from the gripper's
    spatial Jacobian J_G = [J_ω; J_v], bias [α; a] = J̇_G u and velocity [ω; v] (all in W)."""
    r = R_WG @ c_G
    skew = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    J_p = J_G[3:] - skew @ J_G[:3]
    w = V_WG[:3]
    return J_p, Jdu_G[3:] + np.cross(Jdu_G[:3], r) + np.cross(w, np.cross(w, r))


def add_point_mass(
    M: np.ndarray, h: np.ndarray, g: np.ndarray, mass: float, J_p: np.ndarray, Jdu_p: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(M, h, g) with a point mass on J_p: M + m J_pᵀJ_p, h + m J_pᵀ(J̇_p u − g_W), g − m J_pᵀ g_W
    (g: the gravity part of h, −τ_g). New arrays; the inputs are not changed."""
    g_W = np.array([0.0, 0.0, -GRAVITY])
    mJ_T = mass * J_p.T
    return M + mJ_T @ J_p, h + mJ_T @ (Jdu_p - g_W), g - mJ_T @ g_W


@dataclass(frozen=True)
class PayloadEstimate:
    """The layout of the WBC's `payload_estimate` port: [m̂ (kg); ĉ (3, m, in G)]."""

    mass: float = 0.0
    c_G: tuple = (0.0, 0.0, 0.0)
    SIZE: ClassVar[int] = 4

    def to_vector(self) -> np.ndarray:
        return np.array([self.mass, *self.c_G], float)

    @classmethod
    def from_vector(cls, v) -> PayloadEstimate:
        v = np.asarray(v, float)
        return cls(float(v[0]), tuple(float(x) for x in v[1:4]))


PAYLOAD_STATE_FIELDS = (("started", 1), ("t", 1), ("mass", 1), ("c_G", 3), ("N", 9), ("b", 3))


def payload_state_views(state: np.ndarray) -> dict[str, np.ndarray]:
    """Named views of a flat identifier state (`PAYLOAD_STATE_FIELDS`; "N" shaped 3 × 3)."""
    views, o = {}, 0
    for name, n in PAYLOAD_STATE_FIELDS:
        views[name], o = state[o : o + n], o + n
    views["N"] = views["N"].reshape(3, 3)
    return views


def identifier_wants_update(s: dict, until_s: float, now: float) -> bool:
    """Whether a tick at `now` can change the estimate: inside the window, or a restart (time
    went back). Outside it the caller can skip measuring the wrench."""
    started, t = s["started"][0] != 0.0, s["t"][0]
    return (not started or t <= until_s) or (started and now < t)


def identifier_update(
    s: dict,
    t: float,
    w: np.ndarray,
    R_WG: np.ndarray,
    active: bool,
    time_constant_s: float,
    max_mass_kg: float,
    max_offset_m: float,
    until_s: float,
) -> None:
    """One identification tick on the state views `s` (in place; module docstring)."""
    dt = 0.0 if s["started"][0] == 0.0 else t - s["t"][0]
    if dt < 0:  # time went back (a new simulation): start over
        for name in ("mass", "c_G", "N", "b"):
            s[name][...] = 0.0
        dt = 0.0
    s["started"][0] = 1.0
    s["t"][0] = float(t)
    if not (active and t <= until_s and dt > 0 and np.all(np.isfinite(w))):
        return
    beta = min(dt / time_constant_s, 1.0)
    m_raw = min(max(-float(w[5]) / GRAVITY, 0.0), max_mass_kg)
    s["mass"][0] += beta * (m_raw - s["mass"][0])
    A = moment_regressor(np.array([0.0, 0.0, float(w[5])]), R_WG)
    N, b = s["N"], s["b"]
    N += beta * (A.T @ A - N)
    b += beta * (A.T @ w[:3] - b)
    # Tikhonov term toward c = 0: small against a real payload's curvature ((m g)², ~240 N² at
    # 1.6 kg), large against noise on a light or absent one
    c = np.linalg.solve(N + C_PRIOR * np.eye(3), b)
    n = float(np.linalg.norm(c))
    s["c_G"][:] = c if n <= max_offset_m else c * (max_offset_m / n)


class PayloadIdentifier:
    """m̂ and ĉ from the estimated gripper wrench (module docstring); its whole state is the flat
    vector `state` (`PAYLOAD_STATE_FIELDS`), updated by `identifier_update`."""

    def __init__(
        self, time_constant_s: float, max_mass_kg: float, max_offset_m: float, until_s: float
    ):
        for name, v in (
            ("time_constant_s", time_constant_s),
            ("max_mass_kg", max_mass_kg),
            ("max_offset_m", max_offset_m),
        ):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"payload identification: {name} must be finite and > 0, got {v}")
        if math.isnan(until_s) or until_s < 0:
            raise ValueError(
                f"payload identification: until_s must be >= 0 (inf: always), got {until_s}"
            )
        self.time_constant_s = float(time_constant_s)
        self.max_mass_kg = float(max_mass_kg)
        self.max_offset_m = float(max_offset_m)
        self.until_s = float(until_s)
        self.state = np.zeros(sum(n for _, n in PAYLOAD_STATE_FIELDS))
        self._s = payload_state_views(self.state)

    def reset(self) -> None:
        self.state[:] = 0.0

    @property
    def mass(self) -> float:
        return float(self._s["mass"][0])

    @property
    def c_G(self) -> np.ndarray:
        return self._s["c_G"].copy()

    def wants_update(self, now: float) -> bool:
        """Whether a tick at `now` can change the estimate: inside the window, or a restart
        (time went back). Outside it the caller can skip measuring the wrench."""
        return identifier_wants_update(self._s, self.until_s, now)

    @property
    def identifying(self) -> bool:
        return bool(self._s["started"][0] == 0.0 or self._s["t"][0] <= self.until_s)

    def update(self, t: float, w: np.ndarray, R_WG: np.ndarray, active: bool = True) -> None:
        """One tick with the estimated wrench w = [n; f] (environment on the robot, at G, W);
        `active` False (the gripper in wrench mode) holds the estimate."""
        identifier_update(
            self._s,
            t,
            w,
            R_WG,
            active,
            self.time_constant_s,
            self.max_mass_kg,
            self.max_offset_m,
            self.until_s,
        )

    @property
    def estimate(self) -> PayloadEstimate:
        return PayloadEstimate(self.mass, tuple(float(x) for x in self.c_G))

    def wrench(self, R_WG: np.ndarray) -> np.ndarray:
        """ŵ (6,) for the current gripper orientation."""
        return payload_wrench(self.mass, self.c_G, R_WG)
