"""Opening a latched spring-loaded door by commanded gripper forces while trotting through
(Sec. V-C, Figs. 7 and 9).

The behaviour knows the handle's pose X_WH and nothing else of the door — not its width, hinge
side, stiffness, damping, latch or handle spring. Phases (`DoorOpeningCore.step`):

- WAIT until `approach_start`;
- APPROACH: a twist command drives the gripper reference to a target X_T,
  w = sat(k [log(R_T R_refᵀ); p_T − p_ref]) (the `GripperReference` ⊞-integrates it). The target
  servoes the *measured* gripper onto the handle: X_T = X_WH δ̄, with δ̄ the low-passed tracking
  offset δ = X_WGᵀ X_ref (reference in the measured gripper frame; time constant
  `servo_time_constant`, bounded by `servo_max_offset_m/_rad`, updated once the reference is at
  its target). At rest X_ref = X_WH δ̄ ⇒ X_WG = X_WH, whatever steady error the WBC leaves (an
  unmodelled payload, model mass errors);
- CLOSING: the measured gripper pose, low-passed (`measurement_time_constant`, the estimate is
  noisy), is within `grasp_tolerance` / `grasp_angle_tolerance` of the handle; after
  `grasp_dwell` s there (the gripper has closed) the gripper goes to wrench mode;
- UNLOCK (`door_unlock.py`): a wrench planned offline pushes the handle down and towards the door
  until the measured gripper shows the unlock (the handle turned, or the door moving), then PUSH;
- DOOR_STUCK: not unlocked within `unlock_timeout` s (a handle too stiff for the planned
  wrench). Back to motion mode, the gripper opens (output `gripper_command`, the station's: the
  sim releases its weld), the handle springs back, the reference returns to the handle's rest
  pose, and the robot stands;
- GAVE_UP: not pushing `approach_timeout` s after the approach started — the handle is out of
  reach. The gripper holds its reference in motion mode and the robot stands;
- PUSH: the door angle is estimated from the measured gripper orientation — the gripper is rigid
  on the handle, so its x axis (the leaf's normal, about which the lever turns) turns with the
  door about the vertical: θ̂ = the heading of R_WG e_x minus that of R_WG0 e_x (signed: either
  hinge side; the lever's own turn does not enter). The push direction is the handle's initial
  x axis turned by θ̂, d = R_z(θ̂) d₀ (the door's normal: tangent to the handle's arc up to its
  stand-off).
  The magnitude comes from the error between a desired handle speed v_des along d and the
  measured one (J_G u · d), through a PI with anti-windup:
      f = clamp(f_ff + K_p e + K_i ∫e, f_min, f_max),   e = v_des − v·d,
  rate-limited. v_des ramps up to `open_speed`, tapers to 0 over the last 15° before
  `target_angle_deg` (the integral then holds the door against its unknown spring). The command to
  the WBC's contact wrench task is λ_G = [0; −f d + f_down(t) e_z] (the door's wrench on the
  gripper; f_down the unlock's downward push, released over `unlock_release`).
- Walking: once |θ̂| ≥ `walk_start_angle_deg`, a forward base velocity (base-yaw frame) in the
  walking gait until the base has travelled `walk_distance` along its heading at the start;
  then stand. The door pushes the robot sideways (its reaction on the gripper): the lateral drift
  from the walking line and the heading error are fed back (`walk_command`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from alma.common.layouts import DOOR_COMMANDS, declare_block_outputs
from alma.common.so3 import log_so3, yaw_from_wxyz
from alma.control.references import GRIPPER_MOTION, GRIPPER_WRENCH
from alma.manipulation import door_unlock as unlock
from alma.manipulation.checks import require_positive
from alma.manipulation.door_state import (  # noqa: F401 (the behaviour's names, re-exported)
    _OUT,
    _STATUS_ROWS,
    APPROACH,
    CLOSING,
    DOOR_STUCK,
    GAVE_UP,
    PUSH,
    STATUS,
    UNLOCK,
    WAIT,
    WALK_NOT_YET,
    WALKED,
    WALKING,
    WRENCH_PHASES,
    DoorState,
    pack_state,
    unpack_state,
)
from alma.manipulation.pose_integration import pose_exp, pose_from_vector, pose_log
from alma.planning.gait import stand_walk_indices
from alma.robot.model import load_robot_model
from alma.station.ports import GRIPPER_CLOSED, GRIPPER_OPEN

TAPER_RAD = math.radians(15.0)
SERVO_NEAR_M = 0.02  # the tracking offset is learnt once the reference is this close to its target


def door_angle(R_WG: np.ndarray, R_WG0: np.ndarray) -> float:
    """θ̂: the turn of the gripper's x axis about the world vertical since the grasp."""
    x, x0 = np.asarray(R_WG)[:, 0], np.asarray(R_WG0)[:, 0]
    d = math.atan2(x[1], x[0]) - math.atan2(x0[1], x0[0])
    return math.atan2(math.sin(d), math.cos(d))


def push_direction(d0: np.ndarray, theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([c * d0[0] - s * d0[1], s * d0[0] + c * d0[1], 0.0])


def saturate(v: np.ndarray, limit: float) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v if n <= limit or n == 0.0 else v * (limit / n)


def low_pass(x: np.ndarray, target: np.ndarray, dt: float, tau: float) -> np.ndarray:
    """One first-order low-pass step (τ <= 0: no filtering)."""
    a = 1.0 if tau <= 0 else min(1.0, dt / tau)
    return x + a * (np.asarray(target, float) - x)


def servo_twist(
    X_T: RigidTransform, X_ref: RigidTransform, gain: float, speed: float
) -> tuple[np.ndarray, float]:
    """w = sat(k [log(R_T R_refᵀ); p_T − p_ref]) (|ω| ≤ 0.5 rad/s, |v| ≤ `speed`), and
    |p_T − p_ref|: the twist that drives a gripper reference X_ref to a target X_T."""
    e_R = log_so3(X_T.rotation().matrix() @ X_ref.rotation().matrix().T)
    e_p = X_T.translation() - X_ref.translation()
    twist = np.concatenate([saturate(gain * e_R, 0.5), saturate(gain * e_p, speed)])
    return twist, float(np.linalg.norm(e_p))


@dataclass
class DoorCommand:
    twist: np.ndarray  # (6,) [ω; v] in I for the GripperReference
    mode: int
    wrench: np.ndarray  # (6,) λ_G reference [moment; force]
    base_velocity: np.ndarray  # (3,) base-yaw frame
    walk_gait: bool


class DoorOpeningCore:
    def __init__(self, config, X_WH: RigidTransform):
        c = config
        require_positive(
            c,
            "door_opening",
            (
                "rate_hz",
                "approach_speed",
                "approach_gain",
                "grasp_tolerance",
                "grasp_angle_tolerance",
                "force_max",
            ),
        )
        for name in (
            "servo_time_constant",
            "servo_max_offset_m",
            "servo_max_offset_rad",
            "measurement_time_constant",
            "approach_timeout",
        ):
            if not getattr(c, name) >= 0:
                raise ValueError(f"door_opening.{name}: must be >= 0, got {getattr(c, name)}")
        if not 0 <= c.force_min <= c.force_max:
            raise ValueError(
                f"door_opening: need 0 <= force_min <= force_max, got {c.force_min}, {c.force_max}"
            )
        unlock.check_unlock_config(c)
        self.config = c
        self.dt = 1.0 / c.rate_hz
        self.X_WH = X_WH
        x = X_WH.rotation().matrix()[:, 0]
        if np.hypot(x[0], x[1]) < 1e-6:
            raise ValueError(
                "door_opening: the handle frame's x axis (the push direction) is vertical"
            )
        self.d0 = np.array([x[0], x[1]]) / np.hypot(x[0], x[1])
        self.target = math.radians(c.target_angle_deg)

    def desired_speed(self, t: float, s: DoorState) -> float:
        c = self.config
        ramp = 1.0 if c.speed_ramp <= 0 else min(1.0, max(0.0, (t - s.t_push) / c.speed_ramp))
        taper = min(1.0, max(0.0, (self.target - abs(s.theta)) / TAPER_RAD))
        return c.open_speed * ramp * taper

    def walk_command(
        self, along: float, lateral: float, heading_error: float, integral: float = 0.0
    ) -> np.ndarray:
        """[vx, vy, yaw rate] (base-yaw frame) on the walking line: forward at `walk_speed`, the
        lateral drift from the line (which itself runs at `walk_lateral_speed` sideways; PI, the
        drift's `integral` given) and the heading error fed back."""
        c = self.config
        e_h = math.atan2(math.sin(heading_error), math.cos(heading_error))
        lim = c.walk_max_correction
        line = c.walk_lateral_speed * along / c.walk_speed if c.walk_speed > 0 else 0.0
        vy = c.walk_lateral_speed + float(
            np.clip(-c.walk_line_gain * (lateral - line) - c.walk_line_ki * integral, -lim, lim)
        )
        wz = float(np.clip(-c.walk_heading_gain * e_h, -lim, lim))
        return np.array([c.walk_speed, vy, wz])

    def approach_target(self, s: DoorState) -> RigidTransform:
        """X_T = X_WH δ̄: where the reference goes for the measured gripper to reach the handle."""
        return self.X_WH @ pose_exp(s.offset)

    def twist_to(self, X_T: RigidTransform, X_ref: RigidTransform) -> tuple[np.ndarray, float]:
        """w = sat(k [log(R_T R_refᵀ); p_T − p_ref]), and |p_T − p_ref|."""
        c = self.config
        return servo_twist(X_T, X_ref, c.approach_gain, c.approach_speed)

    def _approach(self, s: DoorState, t: float, X_ref: RigidTransform, X_WG: RigidTransform):
        """The approach twist and the grasp check (APPROACH ⇄ CLOSING → UNLOCK); `s` is updated."""
        c = self.config
        twist, e_p = self.twist_to(self.approach_target(s), X_ref)
        if c.servo_time_constant > 0 and e_p <= SERVO_NEAR_M:
            delta = pose_log(X_WG.inverse() @ X_ref)
            offset = low_pass(s.offset, delta, self.dt, c.servo_time_constant)
            s.offset = np.concatenate(
                [
                    saturate(offset[:3], c.servo_max_offset_rad),
                    saturate(offset[3:], c.servo_max_offset_m),
                ]
            )
        e = pose_log(self.X_WH.inverse() @ X_WG)
        s.error = (
            e if s.error is None else low_pass(s.error, e, self.dt, c.measurement_time_constant)
        )
        close = (
            np.linalg.norm(s.error[3:]) <= c.grasp_tolerance
            and np.linalg.norm(s.error[:3]) <= c.grasp_angle_tolerance
        )
        if s.phase == APPROACH and close:
            s.phase, s.t_phase = CLOSING, t
        elif s.phase == CLOSING and not close:
            s.phase, s.t_phase = APPROACH, t
        elif s.phase == CLOSING and t - s.t_phase >= c.grasp_dwell:
            s.phase, s.t_phase, s.t_unlock = UNLOCK, t, t
            s.R_WG0 = X_WG.rotation().matrix().copy()
            s.p_WG0 = tuple(float(v) for v in X_WG.translation())
            twist = np.zeros(6)
        return twist, s

    def _unlock(self, s: DoorState, t: float, X_WG: RigidTransform) -> np.ndarray:
        """The planned unlock wrench λ_G, and the unlock check (UNLOCK → PUSH | DOOR_STUCK)."""
        c = self.config
        s.handle_turn = unlock.handle_turn(X_WG.rotation().matrix(), s.R_WG0)
        s.travel = unlock.unlock_travel(X_WG.translation(), s.p_WG0, self.d0)
        F = unlock.unlock_force(c, self.d0, t, s.t_unlock)
        if unlock.unlocked(c, s.handle_turn, s.travel):
            s.phase, s.t_phase, s.t_push, s.t_unlocked = PUSH, t, t, t
            s.force = float(np.dot(F[:2], self.d0))  # PUSH goes on from the lateral push
            s.integral = max(0.0, s.force - c.force_feedforward) / c.force_ki if c.force_ki else 0.0
        elif t - s.t_unlock >= c.unlock_timeout:
            s.phase, s.t_phase = DOOR_STUCK, t
        return np.concatenate([np.zeros(3), -F])

    def step(
        self,
        s: DoorState,
        t: float,
        X_ref: RigidTransform,
        X_WG: RigidTransform,
        v_WG: np.ndarray,
        base_xy_yaw: tuple[float, float, float],
    ) -> tuple[DoorState, DoorCommand]:
        """One tick: the gripper reference pose X_ref (world), the measured gripper pose X_WG and
        its velocity v_WG (3, world), the base's measured (x, y, yaw)."""
        c = self.config
        s = DoorState(**s.__dict__)
        twist, wrench = np.zeros(6), np.zeros(6)
        if s.phase == WAIT and t >= c.approach_start:
            s.phase, s.t_phase, s.t_approach = APPROACH, t, t
        if (
            s.phase in (APPROACH, CLOSING)
            and c.approach_timeout > 0
            and t - s.t_approach >= c.approach_timeout
        ):
            s.phase, s.t_phase = GAVE_UP, t  # the handle is out of reach: hold the reference, stand
        if s.phase in (APPROACH, CLOSING):
            twist, s = self._approach(s, t, X_ref, X_WG)
        if s.phase == UNLOCK:
            wrench = self._unlock(s, t, X_WG)
        if s.phase == DOOR_STUCK:  # let the handle spring back to its rest pose, and stand
            twist, _ = self.twist_to(self.approach_target(s), X_ref)
            wrench = np.zeros(6)
        if s.phase == PUSH:
            s.theta = door_angle(X_WG.rotation().matrix(), s.R_WG0)
            d = push_direction(self.d0, s.theta)
            s.v_des = self.desired_speed(t, s)
            s.v_along = float(np.dot(v_WG, d))
            e = s.v_des - s.v_along
            integral = s.integral + e * self.dt
            raw = c.force_feedforward + c.force_kp * e + c.force_ki * integral
            if not ((raw > c.force_max and e > 0) or (raw < c.force_min and e < 0)):  # anti-windup
                s.integral = integral
            target = float(np.clip(raw, c.force_min, c.force_max))
            step = c.force_rate_limit * self.dt if c.force_rate_limit > 0 else math.inf
            s.force = float(s.force + np.clip(target - s.force, -step, step))
            wrench[3:] = -s.force * d
            wrench[5] = unlock.release_force_down(c, t, s.t_unlock, s.t_unlocked)
        velocity, walk_gait = np.zeros(3), False
        if (
            s.walk == WALK_NOT_YET
            and s.phase == PUSH
            and abs(s.theta) >= math.radians(c.walk_start_angle_deg)
        ):
            s.walk, s.walk_origin = WALKING, tuple(float(v) for v in base_xy_yaw)
        if s.walk == WALKING:
            x0, y0, h0 = s.walk_origin
            dx, dy = base_xy_yaw[0] - x0, base_xy_yaw[1] - y0
            s.walked = math.cos(h0) * dx + math.sin(h0) * dy
            if s.walked >= c.walk_distance:
                s.walk = WALKED
            else:
                lateral = -math.sin(h0) * dx + math.cos(h0) * dy
                line = c.walk_lateral_speed * s.walked / c.walk_speed if c.walk_speed > 0 else 0.0
                s.line_integral += (lateral - line) * self.dt
                velocity = self.walk_command(
                    s.walked, lateral, base_xy_yaw[2] - h0, s.line_integral
                )
                walk_gait = True
        mode = GRIPPER_WRENCH if s.phase in WRENCH_PHASES else GRIPPER_MOTION
        return s, DoorCommand(twist, mode, wrench, velocity, walk_gait)


class DoorOpening(LeafSystem):
    """Inputs: `estimated_state` (49), `gripper_ref` (19, the GripperReference's world reference).
    Outputs: `twist_command` (6), `mode_command` (1), `wrench_command` (6) for the
    GripperReference; `base_velocity_command` (3), `gait_command` (1) for the planner;
    `gripper_command` (1, the station's: open in DOOR_STUCK); `status` (the `STATUS` names)."""

    def __init__(self, config, X_WH: RigidTransform, gait_names, robot=None):
        super().__init__()
        self.set_name("door_opening")
        self.core = DoorOpeningCore(config, X_WH)
        self._gaits = stand_walk_indices("door_opening", config, gait_names)

        plant, _, model = robot or load_robot_model()  # the diagram's (plant, instance, model)
        self._plant, self._model = plant, model
        self._fk = plant.CreateDefaultContext()
        self._G = plant.GetFrameByName(model.gripper_frame)
        self._x = self.DeclareVectorInputPort("estimated_state", model.nq + model.nv)
        self._ref = self.DeclareVectorInputPort("gripper_ref", 19)
        # pack_state(DoorState) (`DOOR_STATE`), then the outputs (`DOOR_COMMANDS`)
        self._state = self.DeclareDiscreteState(_OUT + DOOR_COMMANDS.size)
        self.DeclareInitializationDiscreteUpdateEvent(self._init)
        self.DeclarePeriodicDiscreteUpdateEvent(self.core.dt, 0.0, self._update)
        declare_block_outputs(self, self._state, _OUT, DOOR_COMMANDS)
        ticket = {self.discrete_state_ticket(self._state)}
        self.DeclareVectorOutputPort(
            "status",
            len(STATUS),
            lambda c, o: o.SetFromVector(self._s(c)[_STATUS_ROWS]),
            prerequisites_of_calc=ticket,
        )
        phase = STATUS.index("phase")
        self.DeclareVectorOutputPort(
            "gripper_command",
            1,
            lambda c, o: o.SetFromVector(
                [GRIPPER_OPEN if self._s(c)[_STATUS_ROWS][phase] == DOOR_STUCK else GRIPPER_CLOSED]
            ),
            prerequisites_of_calc=ticket,
        )

    def _s(self, context) -> np.ndarray:
        return context.get_discrete_state(self._state).get_value()

    def _init(self, context, state):
        x = np.zeros(_OUT + DOOR_COMMANDS.size)
        x[:_OUT] = pack_state(DoorState())
        x[_OUT + DOOR_COMMANDS.index("gait_command")] = self._gaits[0]
        state.get_mutable_vector(self._state).SetFromVector(x)

    def _update(self, context, state):
        x = self._s(context)
        X = self._x.Eval(context)
        m = self._model
        if not np.all(np.isfinite(X)):
            return  # hold the last commands
        s = unpack_state(x)
        self._plant.SetPositionsAndVelocities(self._fk, X)
        X_WG = self._G.CalcPoseInWorld(self._fk)
        v_WG = self._G.CalcSpatialVelocityInWorld(self._fk).translational()
        ref = self._ref.Eval(context)

        X_ref = pose_from_vector(ref[:7]) if np.all(np.isfinite(ref[:7])) else X_WG
        q = X[: m.nq]

        s, cmd = self.core.step(
            s, context.get_time(), X_ref, X_WG, v_WG, (q[4], q[5], yaw_from_wxyz(q[0:4]))
        )
        out = np.concatenate(
            [
                pack_state(s),
                DOOR_COMMANDS.pack(
                    twist_command=cmd.twist,
                    mode_command=cmd.mode,
                    wrench_command=cmd.wrench,
                    base_velocity_command=cmd.base_velocity,
                    gait_command=self._gaits[int(cmd.walk_gait)],
                ),
            ]
        )
        state.get_mutable_vector(self._state).SetFromVector(out)
