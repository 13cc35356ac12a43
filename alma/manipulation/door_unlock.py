"""The door's unlock phase (Sec. V-C, Fig. 9): with the handle grasped, the gripper pushes it
down and towards the door with a wrench planned offline, until the behaviour sees the unlock in
its own estimates; only then does `door.py`'s PUSH start.

- The planned wrench (before the run, from the config; no feedback): the gripper's force on the
  handle F(t) = a(t) (f_lat d₀ − f_down e_z), a(t) = min(1, (t − t_U)/T_ramp), with d₀ the handle's
  push direction (its x axis, horizontal), t_U the unlock phase's start, f_lat =
  `unlock_force_lateral`, f_down = `unlock_force_down`, T_ramp = `unlock_ramp`. The WBC's contact
  wrench task is given the handle's wrench on the gripper, λ_G = [0; −F].
- The unlock, from the measured gripper pose X_WG only (never the simulator's latch):
  - the handle turned: φ̂ = |roll of R_WG0ᵀ R_WG| about the gripper's x axis (the lever turns
    about the leaf's normal, which is the handle frame's x) reaches `unlock_turn_deg`; or
  - the door moves: the gripper's travel along d₀ since t_U, (p_WG − p_WG(t_U))·d₀, reaches
    `unlock_travel_m` (a latched leaf yields a fraction of a millimetre).
- Not unlocked within `unlock_timeout` s: DOOR_STUCK (`door.py`): back to motion mode, the
  reference returns to the handle's rest pose (the gripper lets the handle spring back) and the
  robot stands.
- After the unlock the downward force is released from its value then to 0 over
  `unlock_release` s (the handle springs back), while PUSH takes over the horizontal force,
  starting from its value then.
"""

from __future__ import annotations

import math

import numpy as np

from alma.manipulation.checks import require_positive


def handle_turn(R_WG: np.ndarray, R_WG0: np.ndarray) -> float:
    """φ̂: the gripper's rotation about its own x axis since the grasp (rad, ≥ 0)."""
    M = np.asarray(R_WG0).T @ np.asarray(R_WG)  # in the grasp-time gripper frame
    return abs(math.atan2(M[2, 1], M[1, 1]))


def ramp(t: float, t0: float, duration: float) -> float:
    """a(t) = min(1, max(0, (t − t0)/duration)); 1 for duration ≤ 0."""
    return 1.0 if duration <= 0 else min(1.0, max(0.0, (t - t0) / duration))


def unlock_force(c, d0: np.ndarray, t: float, t0: float) -> np.ndarray:
    """F(t): the planned force of the gripper on the handle (world, N)."""
    a = ramp(t, t0, c.unlock_ramp)
    return a * np.array(
        [c.unlock_force_lateral * d0[0], c.unlock_force_lateral * d0[1], -c.unlock_force_down]
    )


def release_force_down(c, t: float, t_unlock: float, t_unlocked: float) -> float:
    """The downward force after the unlock: from the planned one at the unlock, a(t_unlocked)
    f_down, ramped to 0 over `unlock_release`."""
    a = ramp(t_unlocked, t_unlock, c.unlock_ramp)
    return a * c.unlock_force_down * (1.0 - ramp(t, t_unlocked, c.unlock_release))


def unlock_travel(p_WG: np.ndarray, p_WG0: np.ndarray, d0: np.ndarray) -> float:
    """The gripper's travel along the push direction d₀ (horizontal) since the unlock began."""
    return float((p_WG[0] - p_WG0[0]) * d0[0] + (p_WG[1] - p_WG0[1]) * d0[1])


def unlocked(c, turn: float, travel: float) -> bool:
    """The handle turned past `unlock_turn_deg`, or the gripper moved `unlock_travel_m` along d₀."""
    return turn >= math.radians(c.unlock_turn_deg) or travel >= c.unlock_travel_m


def check_unlock_config(c) -> None:
    require_positive(c, "door_opening", ("unlock_turn_deg", "unlock_travel_m", "unlock_timeout"))
    for name in ("unlock_force_lateral", "unlock_force_down", "unlock_ramp", "unlock_release"):
        if not getattr(c, name) >= 0:
            raise ValueError(f"door_opening.{name}: must be >= 0, got {getattr(c, name)}")
