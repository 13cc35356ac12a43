"""Teleoperation from a gamepad connected to the Meshcat page (`Meshcat.GetGamepad()`).

Standard mapping (W3C "standard" gamepad): left stick up/down → vx, left stick left/right → vy,
right stick left/right → yaw rate; button 0 (A / cross) toggles between `stand` and the
walking gait. Button 1 (B / circle) toggles *arm mode*: the base stops and the sticks move the
gripper (left stick → v_x, v_y; right stick up/down → v_z, left/right → ω_z) through the gripper
reference's twist input; button 2 (X / square) switches the gripper reference's frame between
I and B. Sticks inside the deadband read as zero; the rest is rescaled to [0, 1] so the
command starts smoothly at the deadband's edge.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import LeafSystem

GAIT_TOGGLE_BUTTON, ARM_MODE_BUTTON, FRAME_BUTTON = 0, 1, 2


@dataclass(frozen=True)
class GamepadLimits:
    vx: float = 0.5  # m/s at full stick
    vy: float = 0.3
    yaw_rate: float = 0.6  # rad/s
    deadband: float = 0.1
    gripper_speed: float = 0.1  # m/s at full stick (arm mode)
    gripper_yaw_rate: float = 0.5  # rad/s


def _shape(axis: float, deadband: float) -> float:
    if not np.isfinite(axis) or abs(axis) <= deadband:
        return 0.0
    return float(np.sign(axis) * min(1.0, (abs(axis) - deadband) / (1.0 - deadband)))


def gamepad_to_command(axes, limits: GamepadLimits = GamepadLimits()) -> np.ndarray:
    """[vx, vy, yaw rate] from the stick axes (up and left are negative on a gamepad)."""
    a = list(axes) + [0.0] * max(0, 4 - len(axes))
    d = limits.deadband
    return np.array(
        [
            -limits.vx * _shape(a[1], d),
            -limits.vy * _shape(a[0], d),
            -limits.yaw_rate * _shape(a[2], d),
        ]
    )


def gamepad_to_twist(axes, limits: GamepadLimits = GamepadLimits()) -> np.ndarray:
    """Arm mode: the gripper twist [ω; v] (6) from the stick axes."""
    a = list(axes) + [0.0] * max(0, 4 - len(axes))
    d = limits.deadband
    w = np.zeros(6)
    w[2] = -limits.gripper_yaw_rate * _shape(a[2], d)
    w[3] = -limits.gripper_speed * _shape(a[1], d)
    w[4] = -limits.gripper_speed * _shape(a[0], d)
    w[5] = -limits.gripper_speed * _shape(a[3], d)
    return w


def _pressed(pad, button: int) -> bool:
    v = pad.button_values
    return len(v) > button and np.isfinite(v[button]) and v[button] > 0.5


class GamepadCommand(LeafSystem):
    """Polls the Meshcat gamepad at `rate_hz`; outputs `base_velocity_command` (3) and
    `gait_command` (1): the planner's gait index, toggled by button 0 between `toggle[0]`
    (stand) and `toggle[1]` (the walking gait), starting at `toggle[1]`."""

    def __init__(
        self,
        meshcat,
        toggle: tuple[int, int],
        limits: GamepadLimits = GamepadLimits(),
        rate_hz: float = 20.0,
        gripper_frame: int = 0,
    ):
        super().__init__()
        self.set_name("gamepad_command")
        self._meshcat, self._limits, self._toggle = meshcat, limits, tuple(toggle)
        # [vx, vy, yaw rate, gait index, previous A, arm mode, previous B, frame, previous X, twist (6)]
        x0 = np.zeros(15)
        x0[3] = float(toggle[1])
        x0[7] = float(gripper_frame)  # the gripper reference's frame to start in (0 = I, 1 = B)
        self._state = self.DeclareDiscreteState(x0)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / rate_hz, 0.0, self._poll)
        self.DeclareVectorOutputPort(
            "base_velocity_command",
            3,
            lambda c, o: o.SetFromVector(c.get_discrete_state(self._state).get_value()[:3]),
            prerequisites_of_calc={self.discrete_state_ticket(self._state)},
        )
        self.DeclareVectorOutputPort(
            "gait_command",
            1,
            lambda c, o: o.SetFromVector(c.get_discrete_state(self._state).get_value()[3:4]),
            prerequisites_of_calc={self.discrete_state_ticket(self._state)},
        )
        self.DeclareVectorOutputPort(
            "gripper_twist",
            6,
            lambda c, o: o.SetFromVector(c.get_discrete_state(self._state).get_value()[9:15]),
            prerequisites_of_calc={self.discrete_state_ticket(self._state)},
        )
        self.DeclareVectorOutputPort(
            "gripper_frame",
            1,
            lambda c, o: o.SetFromVector(c.get_discrete_state(self._state).get_value()[7:8]),
            prerequisites_of_calc={self.discrete_state_ticket(self._state)},
        )

    def _poll(self, context, discrete_state):
        x = context.get_discrete_state(self._state).get_value().copy()
        pad = self._meshcat.GetGamepad()
        if pad.index is None:  # no gamepad: stop
            x[:3] = 0.0
            x[9:15] = 0.0
        else:
            for button, prev, slot in ((ARM_MODE_BUTTON, 6, 5), (FRAME_BUTTON, 8, 7)):  # toggles
                pressed = _pressed(pad, button)
                if pressed and x[prev] < 0.5:
                    x[slot] = 1.0 - x[slot]
                x[prev] = 1.0 if pressed else 0.0
            arm = x[5] > 0.5
            x[:3] = 0.0 if arm else gamepad_to_command(pad.axes, self._limits)
            x[9:15] = gamepad_to_twist(pad.axes, self._limits) if arm else 0.0
            pressed = _pressed(pad, GAIT_TOGGLE_BUTTON)
            if pressed and x[4] < 0.5 and not arm:
                x[3] = self._toggle[0] if int(x[3]) == self._toggle[1] else self._toggle[1]
            x[4] = 1.0 if pressed else 0.0
        discrete_state.get_mutable_vector(self._state).SetFromVector(x)
