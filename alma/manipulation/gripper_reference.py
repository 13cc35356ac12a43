"""`GripperReference`: the gripper's desired pose p_IG^des and twist ^I w_IG^des (Section III-A),
as the WBC's gripper ports.

A periodic discrete update at `rate_hz` (Δt = 1/rate_hz, the control period) keeps the reference
X_FG with its twist and acceleration in a frame F ∈ {I, B} (`pose_integration.py`):

- twist mode: p_k = p_{k−1} ⊞ Δt·w_{k−1}, then the reference twist is set to the new command
  w_k (`twist_command`, [ω; v] expressed in F; unconnected = 0, i.e. hold);
- trajectory mode: while a planned `GripperTrajectory` is active the reference is the trajectory
  (in the trajectory's frame); when it ends the last pose is held and twist mode resumes;
- wrench mode (`mode_command` = 1): the WBC tracks a contact wrench instead of the pose, and the
  reference follows the measured gripper pose with zero twist, so going back to motion mode
  does not jump. Wrench mode at or after a trajectory's start time ends (or skips) it.

F follows `frame_command` (0 = I, 1 = B; unconnected = the constructor's `frame`); on a switch
the stored reference is re-expressed through the current base pose, so the commanded world pose
is continuous. Output `gripper_ref` is always the world reference (what the WBC consumes),
computed from the state and the current base pose of `estimated_state`.

Inputs that are not finite (or an unknown frame) are rejected for that tick — the reference is
held (twist 0) and `status[2]` counts the rejected ticks; a non-finite `estimated_state` makes the
system use the last finite base pose. No output is ever NaN.

Ports — inputs: `estimated_state` (nq + nv = 49), `twist_command` (6), `frame_command` (1),
`mode_command` (1), `wrench_command` (6, [moment; force] passed to the WBC in wrench mode).
Outputs: `gripper_ref` (19), `gripper_wrench_ref` (6), `gripper_mode` (1) — the layouts of
`alma/control/references.py` — and `status` (3): [frame, trajectory phase (0 pending, 1 running,
2 done or none), rejected input ticks].
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from alma.control.references import GRIPPER_MOTION, GRIPPER_WRENCH, PORT_SIZES
from alma.manipulation.gripper_trajectory import GripperTrajectory
from alma.manipulation.pose_integration import (
    FRAME_B,
    FRAME_I,
    REFERENCE_SIZE,
    MotionReference,
    base_pose_and_twist,
    box_plus,
    change_frame,
    frame_index,
    pose_from_vector,
    pose_vector,
    reference_from_vector,
    reference_vector,
    to_world,
)
from alma.robot.model import load_robot_model

PENDING, RUNNING, DONE = 0, 1, 2
# status state: [initialised, frame, trajectory phase, rejected ticks]
_VALID, _FRAME, _PHASE, _REJECTED = range(4)


class GripperReference(LeafSystem):
    def __init__(
        self,
        rate_hz: float = 400.0,
        frame: str | int = "I",
        trajectory: GripperTrajectory | None = None,
        initial_pose: RigidTransform | None = None,
    ):
        """`initial_pose` is X_WG at t = 0 (world); without it, the gripper pose measured from
        `estimated_state` at initialization."""
        super().__init__()
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
        self.set_name("gripper_reference")
        self.dt = 1.0 / rate_hz
        self._frame0 = frame_index(frame)
        self._trajectory = trajectory
        self._X_WG0 = initial_pose
        plant, _, model = load_robot_model()
        self._plant, self._nq = plant, model.nq
        self._fk = plant.CreateDefaultContext()
        self._G = plant.GetFrameByName(model.gripper_frame)
        self._x = self.DeclareVectorInputPort("estimated_state", model.nq + model.nv)
        self._twist = self.DeclareVectorInputPort("twist_command", 6)
        self._frame_in = self.DeclareVectorInputPort("frame_command", 1)
        self._mode_in = self.DeclareVectorInputPort("mode_command", 1)
        self._wrench_in = self.DeclareVectorInputPort(
            "wrench_command", PORT_SIZES["gripper_wrench_ref"]
        )
        self._ref = self.DeclareDiscreteState(REFERENCE_SIZE)  # in frame F
        self._cmd = self.DeclareDiscreteState(
            1 + PORT_SIZES["gripper_wrench_ref"]
        )  # [mode; wrench]
        self._base = self.DeclareDiscreteState(13)  # last finite [p_WB; q_WB; V_WB]
        self._anchor = self.DeclareDiscreteState(7)  # [p; q] of a relative trajectory's start, in F
        self._status = self.DeclareDiscreteState(4)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self.dt, 0.0, self._update)
        states = {self.discrete_state_ticket(i) for i in (self._ref, self._base, self._status)}
        self.DeclareVectorOutputPort(
            "gripper_ref",
            PORT_SIZES["gripper_ref"],
            self._calc_ref,
            prerequisites_of_calc=states | {self._x.ticket()},
        )
        self.DeclareVectorOutputPort(
            "gripper_wrench_ref",
            PORT_SIZES["gripper_wrench_ref"],
            lambda c, out: out.SetFromVector(self._command(c)[1:]),
            prerequisites_of_calc={self.discrete_state_ticket(self._cmd)},
        )
        self.DeclareVectorOutputPort(
            "gripper_mode",
            PORT_SIZES["gripper_mode"],
            lambda c, out: out.SetFromVector(self._command(c)[:1]),
            prerequisites_of_calc={self.discrete_state_ticket(self._cmd)},
        )
        self.DeclareVectorOutputPort(
            "status",
            3,
            self._calc_status,
            prerequisites_of_calc={self.discrete_state_ticket(self._status)},
        )

    # ---- state -------------------------------------------------------------------------------

    def _initial(self, context) -> dict[int, np.ndarray]:
        """The state at t = 0: the initial gripper pose, still, in the default frame."""
        x = self._x.Eval(context)
        finite = bool(np.all(np.isfinite(x)))
        if self._X_WG0 is None and not finite:
            raise RuntimeError(
                "GripperReference: estimated_state is not finite at initialization and no "
                "initial_pose was given: there is no gripper pose to start from"
            )
        X_WB, V_WB = (
            base_pose_and_twist(x[: self._nq], x[self._nq :])
            if finite
            else (RigidTransform(), np.zeros(6))
        )
        X_WG = self._X_WG0 if self._X_WG0 is not None else self._measured_X_WG(x)
        ref = change_frame(MotionReference.still(X_WG), FRAME_I, self._frame0, X_WB, V_WB)
        phase = PENDING if self._trajectory is not None else DONE
        return {
            self._ref: reference_vector(ref),
            self._cmd: np.zeros(1 + PORT_SIZES["gripper_wrench_ref"]),
            self._base: np.concatenate([pose_vector(X_WB), V_WB]),
            self._anchor: pose_vector(ref.X),
            self._status: np.array([1.0, self._frame0, phase, 0.0]),
        }

    def _initialize(self, context, state):
        for index, value in self._initial(context).items():
            state.get_mutable_vector(index).SetFromVector(value)

    def _read(self, context, index) -> np.ndarray:
        """A state group, or its initial value before initialization (evaluated by another system)."""
        if context.get_discrete_state(self._status).get_value()[_VALID] < 0.5:
            return self._initial(context)[index]
        return context.get_discrete_state(index).get_value()

    def _command(self, context) -> np.ndarray:
        return self._read(context, self._cmd)

    def _measured_X_WG(self, x) -> RigidTransform:
        self._plant.SetPositions(self._fk, x[: self._nq])
        return self._G.CalcPoseInWorld(self._fk)

    def _base_now(self, context) -> tuple[RigidTransform, np.ndarray, np.ndarray | None]:
        """(X_WB, V_WB, x): from `estimated_state` when finite (x), else the last finite one (x = None)."""
        x = self._x.Eval(context)
        if np.all(np.isfinite(x)):
            X_WB, V_WB = base_pose_and_twist(x[: self._nq], x[self._nq :])
            return X_WB, V_WB, x
        base = self._read(context, self._base)
        return pose_from_vector(base[:7]), base[7:13].copy(), None

    # ---- outputs -----------------------------------------------------------------------------

    def _calc_ref(self, context, out):
        ref_vec = self._read(context, self._ref)
        ref = reference_from_vector(ref_vec)
        if int(self._read(context, self._status)[_FRAME]) == FRAME_B:
            X_WB, V_WB, _ = self._base_now(context)
            ref = to_world(ref, X_WB, V_WB)
        out.SetFromVector(reference_vector(ref, ref_vec[3:7]))

    def _calc_status(self, context, out):
        out.SetFromVector(self._read(context, self._status)[1:])

    # ---- the periodic update -----------------------------------------------------------------

    def _inputs(
        self, context, frame: int, cmd: np.ndarray
    ) -> tuple[np.ndarray, int, np.ndarray, bool]:
        """(twist, frame, [mode; wrench], rejected): the commands, each held when not finite."""
        rejected = False
        w = np.zeros(6)
        if self._twist.HasValue(context):
            w = np.asarray(self._twist.Eval(context), float)
            if not np.all(np.isfinite(w)):
                w, rejected = np.zeros(6), True
        if self._frame_in.HasValue(context):
            f = float(self._frame_in.Eval(context)[0])
            if np.isfinite(f) and round(f) in (FRAME_I, FRAME_B):
                frame = int(round(f))
            else:
                rejected = True
        else:
            frame = self._frame0
        cmd = cmd.copy()
        if self._mode_in.HasValue(context):
            m = float(self._mode_in.Eval(context)[0])
            if np.isfinite(m) and round(m) in (GRIPPER_MOTION, GRIPPER_WRENCH):
                cmd[0] = round(m)
            else:
                rejected = True
        if self._wrench_in.HasValue(context):
            wrench = np.asarray(self._wrench_in.Eval(context), float)
            if np.all(np.isfinite(wrench)):
                cmd[1:] = wrench
            else:
                rejected = True
        return w, frame, cmd, rejected

    def _update(self, context, state):
        status = self._read(context, self._status).copy()
        status[_VALID] = 1.0
        t = context.get_time()
        stored = self._read(context, self._ref)
        ref = reference_from_vector(stored)
        frame, phase = int(status[_FRAME]), int(status[_PHASE])
        X_WB, V_WB, x = self._base_now(context)
        w, frame_cmd, cmd, rejected = self._inputs(context, frame, self._read(context, self._cmd))
        traj = self._trajectory
        if cmd[0] == GRIPPER_WRENCH and phase != DONE and t >= traj.start_time:
            phase = DONE  # wrench mode ends (or skips) the planned trajectory
        tracking = cmd[0] == GRIPPER_MOTION and phase != DONE and t >= traj.start_time
        # p_k = p_{k−1} ⊞ Δt w_{k−1}: the twist held over the last period, in the frame it was given in.
        ref = MotionReference(box_plus(ref.X, ref.V, self.dt), ref.V, ref.A)
        target = traj.frame if tracking else frame_cmd
        ref = change_frame(ref, frame, target, X_WB, V_WB)
        if cmd[0] == GRIPPER_WRENCH:
            X = ref.X
            if x is not None:
                X_WG = self._measured_X_WG(x)
                X = X_WG if target == FRAME_I else X_WB.inverse() @ X_WG
            ref = MotionReference.still(X)
        elif tracking:
            anchor = pose_from_vector(self._read(context, self._anchor))
            if phase == PENDING:
                anchor, phase = ref.X, RUNNING
                state.get_mutable_vector(self._anchor).SetFromVector(pose_vector(anchor))
            ref = traj.evaluate(t, anchor)
            if t >= traj.end_time:
                phase = DONE
        else:
            ref = MotionReference(ref.X, w, np.zeros(6))
        status[_FRAME], status[_PHASE] = target, phase
        status[_REJECTED] += rejected
        state.get_mutable_vector(self._ref).SetFromVector(reference_vector(ref, stored[3:7]))
        state.get_mutable_vector(self._cmd).SetFromVector(cmd)
        state.get_mutable_vector(self._status).SetFromVector(status)
        if x is not None:
            state.get_mutable_vector(self._base).SetFromVector(
                np.concatenate([pose_vector(X_WB), V_WB])
            )
