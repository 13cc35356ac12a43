"""Picking up a box together with a human, carrying it where the human pulls, and putting it
down on a target (Sec. V-B, Fig. 6: "a collaborative payload delivery task").

The behaviour is told the pose X_WH of the box's grasp frame as it rests (like the door's handle)
and the place position p_T where that frame goes at the end; not the box's mass (the WBC's
payload identification, `alma/estimation/payload.py`, finds what the gripper carries), nor the
human's path. Phases (`BoxDeliveryCore.step`), with the gripper command of each (`GRIPPER_OPEN`
or closed, the station's `gripper_command`):

- WAIT (open) until `approach_start`;
- APPROACH (open): a twist drives the gripper reference X_ref to the target X_WH δ̄, as the door's
  approach (`door.servo_twist`; δ̄ the low-passed offset of the reference in the measured gripper
  frame, so the measured gripper X_WG ends on X_WH whatever steady error the WBC leaves);
- CLOSING (closed): the low-passed measured gripper within `grasp_tolerance` /
  `grasp_angle_tolerance` of X_WH; the gripper closes (the sim's compliant capture, then its
  weld) and after `grasp_dwell` s the lift starts;
- LIFT (closed): X_ref = X_0 + e_z h σ(s), σ = 3s² − 2s³, s = (t − t_0)/`lift_duration`
  (X_0 the reference at the start; the twist is σ̇ h e_z plus the servo on the rest), then
  `lift_settle` s; the human lifts its end as the box leaves the table;
- CARRY (closed): the reference is held in the base frame B and force-triggered walking is
  enabled (the behaviour's `walk_enable` output): the robot walks where the human pulls. Once
  the walker has walked and has then stood, or the measured gripper has been within
  `place_radius` of p_T's x–y, for `place_delay` s: PLACE (walking disabled, the robot stands);
- PLACE (closed, frame I): the reference goes to p_T in two strokes: across at its height until
  it is within `place_xy_tolerance` of p_T's x–y, then down to p_T (orientation held), and rests
  there `place_settle` s;
- RELEASE (open) for `release_dwell` s; RETREAT (open): the reference backs off along −x_G by
  `retreat_distance` and rises by `retreat_height`; DONE (open): held, the robot stands;
- GAVE_UP (open): no grasp within `approach_timeout` s of the approach's start; the reference is
  held and the robot stands.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from alma.common.layouts import FORCE_WALKING_STATUS, Layout, declare_block_outputs
from alma.manipulation.checks import require_positive
from alma.manipulation.door import SERVO_NEAR_M, low_pass, saturate, servo_twist
from alma.manipulation.pose_integration import (
    FRAME_B,
    FRAME_I,
    pose_exp,
    pose_from_vector,
    pose_log,
    pose_vector,
)
from alma.robot.model import load_robot_model
from alma.station.ports import GRIPPER_CLOSED, GRIPPER_OPEN

PHASES = (
    "WAIT",
    "APPROACH",
    "CLOSING",
    "LIFT",
    "CARRY",
    "PLACE",
    "RELEASE",
    "RETREAT",
    "DONE",
    "GAVE_UP",
)
WAIT, APPROACH, CLOSING, LIFT, CARRY, PLACE, RELEASE, RETREAT, DONE, GAVE_UP = range(len(PHASES))
OPEN_PHASES = (WAIT, APPROACH, RELEASE, RETREAT, DONE, GAVE_UP)

#: The behaviour's discrete state: the phase and when it (or its stage) began, the approach's
#: servo offset δ̄ and low-passed grasp error (pose_log, 6 each), the reference pose a phase
#: started from [p; q], whether the walker walked (and when it last did), the place stroke
#: (0 across, 1 down) and the start of the approach.
BOX_STATE = Layout(
    "box_delivery_state",
    [
        ("phase", 1),
        ("t_phase", 1),
        ("offset", 6),
        ("error", 6),
        ("X_start", 7),
        ("walked", 1),
        ("t_walk", 1),
        ("stroke", 1),
        ("t_approach", 1),
        ("t_stage", 1),
    ],
)
#: Its commands: the GripperReference's twist (in the commanded frame) and frame, the station's
#: gripper command, the walker's enable.
BOX_COMMANDS = Layout(
    "box_delivery_commands",
    [("twist_command", 6), ("frame_command", 1), ("gripper_command", 1), ("walk_enable", 1)],
)
STATUS = ("phase", "gripper_open", "walk_enabled", "grasp_error_m")


@dataclass
class BoxCommand:
    twist: np.ndarray  # (6,) [ω; v] in `frame`
    frame: int
    gripper: int
    walk: bool


def smoothstep(s: float) -> tuple[float, float]:
    """(σ, dσ/ds) of σ = 3s² − 2s³ on [0, 1] (clipped)."""
    s = min(1.0, max(0.0, s))
    return s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s)


class BoxDeliveryCore:
    def __init__(self, config, X_WH: RigidTransform):
        c = config
        require_positive(
            c,
            "box_delivery",
            (
                "rate_hz",
                "approach_speed",
                "approach_gain",
                "grasp_tolerance",
                "grasp_angle_tolerance",
                "lift_duration",
                "place_xy_tolerance",
            ),
        )
        if len(c.place_position) != 3:
            raise ValueError("box_delivery.place_position: needs [x, y, z]")
        self.config = c
        self.dt = 1.0 / c.rate_hz
        self.X_WH = X_WH
        self.p_T = np.asarray(c.place_position, float)

    def initial(self) -> np.ndarray:
        x = np.zeros(BOX_STATE.size)
        x[BOX_STATE["X_start"]] = pose_vector(RigidTransform())
        x[BOX_STATE["error"]] = 1.0  # (rad, m): far until measured
        return x

    def _approach(self, s, t: float, X_ref: RigidTransform, X_WG: RigidTransform) -> np.ndarray:
        """The approach twist and the grasp check (APPROACH ⇄ CLOSING → LIFT); `s` updated."""
        c = self.config
        X_T = self.X_WH @ pose_exp(s["offset"])
        twist, e_p = servo_twist(X_T, X_ref, c.approach_gain, c.approach_speed)
        if c.servo_time_constant > 0 and e_p <= SERVO_NEAR_M:
            delta = low_pass(
                s["offset"], pose_log(X_WG.inverse() @ X_ref), self.dt, c.servo_time_constant
            )
            s["offset"][:3] = saturate(delta[:3], c.servo_max_offset_rad)
            s["offset"][3:] = saturate(delta[3:], c.servo_max_offset_m)
        e = pose_log(self.X_WH.inverse() @ X_WG)
        s["error"][:] = low_pass(s["error"], e, self.dt, c.measurement_time_constant)
        close = (
            np.linalg.norm(s["error"][3:]) <= c.grasp_tolerance
            and np.linalg.norm(s["error"][:3]) <= c.grasp_angle_tolerance
        )
        phase = int(s["phase"][0])
        if phase == APPROACH and close:
            self._enter(s, CLOSING, t)
        elif phase == CLOSING and not close:
            self._enter(s, APPROACH, t)
        elif phase == CLOSING and t - s["t_phase"][0] >= c.grasp_dwell:
            self._enter(s, LIFT, t, X_ref)
            twist = np.zeros(6)
        return twist

    @staticmethod
    def _enter(s, phase: int, t: float, X_start: RigidTransform | None = None) -> None:
        s["phase"][0], s["t_phase"][0], s["t_stage"][0] = phase, t, t
        if X_start is not None:
            s["X_start"][:] = pose_vector(X_start)

    def _lift(self, s, t: float, X_ref: RigidTransform) -> np.ndarray:
        c = self.config
        X_0 = pose_from_vector(s["X_start"])
        sigma, dsigma = smoothstep((t - s["t_phase"][0]) / c.lift_duration)
        X_T = RigidTransform(X_0.rotation(), X_0.translation() + [0.0, 0.0, c.lift_height * sigma])
        twist, _ = servo_twist(X_T, X_ref, c.approach_gain, c.approach_speed)
        twist[5] += c.lift_height * dsigma / c.lift_duration
        if t - s["t_phase"][0] >= c.lift_duration + c.lift_settle:
            self._enter(s, CARRY, t)
        return twist

    def _place(self, s, t: float, X_ref: RigidTransform) -> np.ndarray:
        c = self.config
        X_0 = pose_from_vector(s["X_start"])
        across = s["stroke"][0] < 0.5
        p = np.array([self.p_T[0], self.p_T[1], X_0.translation()[2] if across else self.p_T[2]])
        twist, e_p = servo_twist(
            RigidTransform(X_0.rotation(), p), X_ref, c.approach_gain, c.place_speed
        )
        if across and np.linalg.norm(X_ref.translation()[:2] - p[:2]) <= c.place_xy_tolerance:
            s["stroke"][0], s["t_stage"][0] = 1.0, t
        if across or e_p > c.grasp_tolerance:
            s["t_stage"][0] = t
        elif t - s["t_stage"][0] >= c.place_settle:
            self._enter(s, RELEASE, t, X_ref)
        return twist

    def step(
        self, x: np.ndarray, t: float, X_ref: RigidTransform, X_WG: RigidTransform, walking: bool
    ) -> tuple[np.ndarray, BoxCommand]:
        """One tick: the state vector (`BOX_STATE`), the world gripper reference X_ref, the
        measured gripper pose X_WG, whether the force-triggered walker is walking."""
        c = self.config
        x = np.array(x, float)
        s = BOX_STATE.view(x)
        phase = int(s["phase"][0])
        twist = np.zeros(6)
        if phase == WAIT and t >= c.approach_start:
            self._enter(s, APPROACH, t)
            s["t_approach"][0] = t
            phase = APPROACH
        if phase in (APPROACH, CLOSING):
            if c.approach_timeout > 0 and t - s["t_approach"][0] >= c.approach_timeout:
                self._enter(s, GAVE_UP, t)
            else:
                twist = self._approach(s, t, X_ref, X_WG)
        elif phase == LIFT:
            twist = self._lift(s, t, X_ref)
        elif phase == CARRY:
            near = np.linalg.norm(X_WG.translation()[:2] - self.p_T[:2]) <= c.place_radius
            if walking and not near:
                s["walked"][0], s["t_walk"][0] = 1.0, t
            elif s["walked"][0] > 0.5 and t - s["t_walk"][0] >= c.place_delay:
                self._enter(s, PLACE, t, X_ref)
                s["stroke"][0] = 0.0
        elif phase == PLACE:
            twist = self._place(s, t, X_ref)
        elif phase == RELEASE and t - s["t_phase"][0] >= c.release_dwell:
            X_0 = pose_from_vector(s["X_start"])
            back = X_0.rotation().matrix()[:, 0] * -c.retreat_distance
            X_R = RigidTransform(
                X_0.rotation(), X_0.translation() + back + [0.0, 0.0, c.retreat_height]
            )
            self._enter(s, RETREAT, t, X_R)
        elif phase == RETREAT:
            twist, e_p = servo_twist(
                pose_from_vector(s["X_start"]), X_ref, c.approach_gain, c.place_speed
            )
            if e_p <= c.grasp_tolerance:
                self._enter(s, DONE, t)
        phase = int(s["phase"][0])
        gripper = GRIPPER_OPEN if phase in OPEN_PHASES else GRIPPER_CLOSED
        return x, BoxCommand(twist, FRAME_B if phase == CARRY else FRAME_I, gripper, phase == CARRY)


class BoxDelivery(LeafSystem):
    """Inputs: `estimated_state` (49), `gripper_ref` (19, the GripperReference's world
    reference), `walker_status` (the `ForceTriggeredWalking` status; unconnected: not walking).
    Outputs: `twist_command` (6), `frame_command` (1) for the GripperReference;
    `gripper_command` (1) for the station; `walk_enable` (1) for the walker; `status` (`STATUS`)."""

    def __init__(self, config, X_WH: RigidTransform, robot=None):
        super().__init__()
        self.set_name("box_delivery")
        self.core = BoxDeliveryCore(config, X_WH)
        plant, _, model = robot or load_robot_model()  # the diagram's (plant, instance, model)
        self._plant, self._model = plant, model
        self._fk = plant.CreateDefaultContext()
        self._G = plant.GetFrameByName(model.gripper_frame)
        self._x = self.DeclareVectorInputPort("estimated_state", model.nq + model.nv)
        self._ref = self.DeclareVectorInputPort("gripper_ref", 19)
        self._walker = self.DeclareVectorInputPort("walker_status", FORCE_WALKING_STATUS.size)
        n = BOX_STATE.size
        self._state = self.DeclareDiscreteState(n + BOX_COMMANDS.size)
        self.DeclareInitializationDiscreteUpdateEvent(self._init)
        self.DeclarePeriodicDiscreteUpdateEvent(self.core.dt, 0.0, self._update)
        declare_block_outputs(self, self._state, n, BOX_COMMANDS)
        ticket = {self.discrete_state_ticket(self._state)}
        self.DeclareVectorOutputPort(
            "status", len(STATUS), self._status, prerequisites_of_calc=ticket
        )

    def _s(self, context) -> np.ndarray:
        return context.get_discrete_state(self._state).get_value()

    def _status(self, context, out):
        x = self._s(context)
        s, cmd = BOX_STATE.view(x[: BOX_STATE.size]), BOX_COMMANDS.view(x[BOX_STATE.size :])
        err = float(np.linalg.norm(s["error"][3:]))
        out.SetFromVector([s["phase"][0], cmd["gripper_command"][0], cmd["walk_enable"][0], err])

    def _init(self, context, state):
        cmd = BOX_COMMANDS.pack(
            twist_command=np.zeros(6),
            frame_command=FRAME_I,
            gripper_command=GRIPPER_OPEN,
            walk_enable=0.0,
        )
        state.get_mutable_vector(self._state).SetFromVector(np.r_[self.core.initial(), cmd])

    def _update(self, context, state):
        X = self._x.Eval(context)
        if not np.all(np.isfinite(X)):
            return  # hold the last commands
        self._plant.SetPositions(self._fk, X[: self._model.nq])
        X_WG = self._G.CalcPoseInWorld(self._fk)
        ref = self._ref.Eval(context)
        X_ref = pose_from_vector(ref[:7]) if np.all(np.isfinite(ref[:7])) else X_WG
        walking = self._walker.HasValue(context) and (
            self._walker.Eval(context)[FORCE_WALKING_STATUS.index("walking")] > 0.5
        )
        x, cmd = self.core.step(
            self._s(context)[: BOX_STATE.size], context.get_time(), X_ref, X_WG, walking
        )
        out = BOX_COMMANDS.pack(
            twist_command=cmd.twist,
            frame_command=cmd.frame,
            gripper_command=cmd.gripper,
            walk_enable=float(cmd.walk),
        )
        state.get_mutable_vector(self._state).SetFromVector(np.r_[x, out])
