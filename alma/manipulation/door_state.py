"""The door behaviour's state (`DoorState`), its phases, and its vector form in the
LeafSystem's discrete state (`DOOR_STATE`, then the commands `DOOR_COMMANDS`); `status` names."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from alma.common.layouts import DOOR_SCALARS, DOOR_STATE

WAIT, APPROACH, CLOSING, PUSH, GAVE_UP, UNLOCK, DOOR_STUCK = 0, 1, 2, 3, 4, 5, 6
WRENCH_PHASES = (UNLOCK, PUSH)
WALK_NOT_YET, WALKING, WALKED = 0, 1, 2


@dataclass
class DoorState:
    phase: int = WAIT
    t_phase: float = 0.0  # when the phase (or the dwell) started
    theta: float = 0.0
    force: float = 0.0
    integral: float = 0.0
    v_des: float = 0.0
    v_along: float = 0.0
    walk: int = WALK_NOT_YET
    walk_origin: tuple = (0.0, 0.0, 0.0)  # base x, y, heading at the walk's start
    walked: float = 0.0
    R_WG0: np.ndarray | None = None  # measured at the grasp
    t_push: float = 0.0
    line_integral: float = 0.0  # ∫ lateral drift dt (m·s)
    offset: np.ndarray = field(
        default_factory=lambda: np.zeros(6)
    )  # δ̄ (pose_log): the reference in the measured gripper frame
    error: np.ndarray | None = (
        None  # (6, pose_log of X_WHᵀ X_WG) low-passed: the measured gripper at the handle
    )
    t_approach: float = 0.0  # when the approach started
    t_unlock: float = 0.0  # when the unlock phase started
    t_unlocked: float = 0.0  # when the unlock was seen (0: not yet)
    handle_turn: float = 0.0  # φ̂ (rad)
    travel: float = 0.0  # m along d₀ since the unlock started
    p_WG0: tuple = (0.0, 0.0, 0.0)  # the measured gripper position then


STATUS = (
    "phase",
    "door_angle_rad",
    "force_N",
    "desired_speed",
    "measured_speed",
    "walk",
    "walked_m",
    "push_start_s",
    "unlock_start_s",
    "unlocked_s",
    "handle_angle_rad",
    "unlock_travel_m",
)
_SCALARS = DOOR_SCALARS
_STATUS_ROWS = [
    DOOR_STATE.index(n)
    for n in (
        "phase",
        "theta",
        "force",
        "v_des",
        "v_along",
        "walk",
        "walked",
        "t_push",
        "t_unlock",
        "t_unlocked",
        "handle_turn",
        "travel",
    )
]
_OUT = DOOR_STATE.size  # the commands (`DOOR_COMMANDS`) follow the DoorState in the state vector


def pack_state(s: DoorState) -> np.ndarray:
    """The DoorState as the LeafSystem's discrete state (before the commands)."""
    R0 = s.R_WG0 if s.R_WG0 is not None else np.eye(3)
    has_error = s.error is not None
    return DOOR_STATE.pack(
        **{n: float(getattr(s, n)) for n in _SCALARS},
        walk_origin=s.walk_origin,
        R_WG0=np.ravel(R0),
        offset=s.offset,
        has_error=float(has_error),
        error=s.error if has_error else np.zeros(6),
        p_WG0=s.p_WG0,
    )


def unpack_state(x: np.ndarray) -> DoorState:
    v = dict(zip(_SCALARS, (float(a) for a in x[DOOR_STATE["scalars"]])))
    v["phase"], v["walk"] = int(v["phase"]), int(v["walk"])
    L = DOOR_STATE
    return DoorState(
        **v,
        walk_origin=tuple(float(a) for a in x[L["walk_origin"]]),
        R_WG0=x[L["R_WG0"]].reshape(3, 3).copy(),
        offset=x[L["offset"]].copy(),
        error=x[L["error"]].copy() if x[L.index("has_error")] > 0.5 else None,
        p_WG0=tuple(float(a) for a in x[L["p_WG0"]]),
    )
