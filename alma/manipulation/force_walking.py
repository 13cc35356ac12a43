"""Force-triggered walking (Sec. V-B, Fig. 6): the robot walks where the gripper is pulled.

The input is the *estimated* contact wrench on the gripper (`ContactForceEstimator`, from the
measured joint torques — never the simulator's truth). Each tick of `ForceWalkingCore.step`:

1. f = the horizontal (x–y, world) part of the gripper force, minus a bias, low-passed with
   time constant τ_f;
2. trigger: ‖f‖ > `threshold` starts walking (gait `walk_gait`) — from `enable_after` on (the
   landing and a payload settling in the grip look like pulls);
3. speed: s = min(`gain`·(‖f‖ − `deadband`), `max_speed`) for ‖f‖ > `deadband`, else 0, in the
   direction of f, rotated into the base-yaw frame (the planner's command frame); optionally a
   yaw rate `yaw_gain`·∠f (turn to face the pull), limited to `max_yaw_rate`;
4. smoothing: the command moves towards that target at most `max_acceleration` (m/s², and the
   same number in rad/s² for the yaw rate);
5. timeout: after ‖f‖ stayed ≤ `deadband` (no speed asked) for `timeout` s and the command has
   come to rest, the gait goes back to `stand_gait`.

The force λ_G is the environment's on the gripper, i.e. the direction the human pulls.
The optional input `enable` (1; unconnected = enabled) gates step 2 like `enable_after`: a
behaviour that is still picking up or putting down its load holds the robot standing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import LeafSystem

from alma.common.layouts import FORCE_WALKING_STATE, FORCE_WALKING_STATUS, LAMBDA
from alma.common.so3 import yaw_from_wxyz
from alma.manipulation.checks import require_positive
from alma.planning.gait import stand_walk_indices
from alma.robot.model import load_robot_model

GRIPPER_FORCE = LAMBDA["gripper_force"]
S = FORCE_WALKING_STATE


@dataclass
class ForceWalkingState:
    force: np.ndarray  # (2,) filtered horizontal force, W
    command: np.ndarray  # (3,) [vx, vy, yaw rate], base-yaw frame
    walking: bool = False
    quiet_since: float = 0.0  # last time the force asked for motion


class ForceWalkingCore:
    def __init__(self, config):
        c = config
        if not 0 <= c.deadband <= c.threshold:
            raise ValueError(
                f"force_walking: need 0 <= deadband <= threshold, got {c.deadband}, {c.threshold}"
            )
        require_positive(c, "force_walking", ("gain", "max_speed", "max_acceleration", "rate_hz"))
        if c.timeout < 0 or c.force_time_constant < 0:
            raise ValueError("force_walking: timeout and force_time_constant must be >= 0")
        if len(c.force_offset) != 2:
            raise ValueError(
                f"force_walking.force_offset: needs 2 values, got {len(c.force_offset)}"
            )
        self.config = c
        self.dt = 1.0 / c.rate_hz

    def initial(self) -> ForceWalkingState:
        return ForceWalkingState(np.zeros(2), np.zeros(3))

    def target(self, force: np.ndarray, yaw: float) -> np.ndarray:
        """The unsmoothed command [vx, vy, yaw rate] (base-yaw frame) for a filtered force (W)."""
        c = self.config
        n = float(np.linalg.norm(force))
        if n <= c.deadband or n == 0.0:
            return np.zeros(3)
        speed = min(c.gain * (n - c.deadband), c.max_speed)
        cy, sy = math.cos(yaw), math.sin(yaw)
        d = np.array([cy * force[0] + sy * force[1], -sy * force[0] + cy * force[1]]) / n
        wz = float(np.clip(c.yaw_gain * math.atan2(d[1], d[0]), -c.max_yaw_rate, c.max_yaw_rate))
        return np.array([speed * d[0], speed * d[1], wz])

    def step(
        self, s: ForceWalkingState, t: float, gripper_force_w, yaw: float, enabled: bool = True
    ) -> ForceWalkingState:
        """One tick at time t; `gripper_force_w` is the estimated force on the gripper (3, W);
        not `enabled`: as before `enable_after` (no walking)."""
        c = self.config
        f = np.asarray(gripper_force_w, float)[:2] - np.asarray(c.force_offset, float)
        if not np.all(np.isfinite(f)) or not math.isfinite(yaw):
            f = s.force  # hold the last estimate
        a = 1.0 if c.force_time_constant <= 0 else min(1.0, self.dt / c.force_time_constant)
        force = (1 - a) * s.force + a * f
        n = float(np.linalg.norm(force))
        walking, quiet_since = s.walking, s.quiet_since
        if t < c.enable_after or not enabled:
            walking = False
        elif n > c.threshold or (walking and n > c.deadband):
            walking, quiet_since = True, t
        target = self.target(force, yaw) if walking else np.zeros(3)
        step = c.max_acceleration * self.dt
        command = s.command + np.clip(target - s.command, -step, step)
        if walking and t - quiet_since >= c.timeout and np.all(np.abs(command) < 1e-9):
            walking = False
        return ForceWalkingState(force, command, walking, quiet_since)


class ForceTriggeredWalking(LeafSystem):
    """Inputs: `contact_forces` (18, the estimator's λ), `estimated_state` (for the base yaw).
    Outputs: `base_velocity_command` (3) and `gait_command` (1: an index into the planner's
    `gait_names`) for the `LocomotionPlanner`; `status` (4): [walking, ‖f‖ filtered, f_x, f_y]."""

    def __init__(self, config, gait_names, robot=None):
        super().__init__()
        self.set_name("force_triggered_walking")
        self.core = ForceWalkingCore(config)
        self._gaits = stand_walk_indices("force_walking", config, gait_names)

        _, _, model = robot or load_robot_model()  # the diagram's (plant, instance, model)
        self._nq = model.nq
        self._forces = self.DeclareVectorInputPort("contact_forces", 18)
        self._x = self.DeclareVectorInputPort("estimated_state", model.nq + model.nv)
        self._enable = self.DeclareVectorInputPort("enable", 1)
        self._state = self.DeclareDiscreteState(FORCE_WALKING_STATE.size)
        self.DeclarePeriodicDiscreteUpdateEvent(self.core.dt, 0.0, self._update)
        ticket = {self.discrete_state_ticket(self._state)}
        self.DeclareVectorOutputPort(
            "base_velocity_command",
            3,
            lambda c, o: o.SetFromVector(self._s(c)[S["command"]]),
            prerequisites_of_calc=ticket,
        )
        self.DeclareVectorOutputPort(
            "gait_command",
            1,
            lambda c, o: o.SetFromVector([self._gaits[int(self._s(c)[S.index("walking")] > 0.5)]]),
            prerequisites_of_calc=ticket,
        )
        self.DeclareVectorOutputPort(
            "status", FORCE_WALKING_STATUS.size, self._status, prerequisites_of_calc=ticket
        )

    def _s(self, context) -> np.ndarray:
        return context.get_discrete_state(self._state).get_value()

    def _status(self, context, out):
        x = self._s(context)
        f = x[S["force"]]
        out.SetFromVector(
            FORCE_WALKING_STATUS.pack(
                walking=x[S.index("walking")], force_norm=np.linalg.norm(f), fx=f[0], fy=f[1]
            )
        )

    def _update(self, context, state):
        x = self._s(context)
        s = ForceWalkingState(
            x[S["force"]].copy(),
            x[S["command"]].copy(),
            bool(x[S.index("walking")] > 0.5),
            float(x[S.index("quiet_since")]),
        )
        q = self._x.Eval(context)[: self._nq]
        yaw = yaw_from_wxyz(q[0:4]) if np.all(np.isfinite(q[0:4])) else float("nan")
        enabled = not self._enable.HasValue(context) or self._enable.Eval(context)[0] > 0.5
        f = self._forces.Eval(context)[GRIPPER_FORCE]
        s = self.core.step(s, context.get_time(), f, yaw, enabled)
        state.get_mutable_vector(self._state).SetFromVector(
            S.pack(
                force=s.force,
                command=s.command,
                walking=float(s.walking),
                quiet_since=s.quiet_since,
            )
        )
