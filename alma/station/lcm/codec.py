"""Conversions between the LCM messages (`lcmtypes/`) and the robot's vectors, with validation.

Plain functions over numpy arrays and the generated message classes; no Drake systems.
Messages carry named arrays: decoding maps every joint (and foot) by name onto
`RobotModel.joint_names` order, so the sender's order does not matter, and rejects — never
repairs — a message that does not describe exactly this robot:

    wrong_size      array lengths disagree with their count, or the count is not the robot's
    unknown_name    a joint or foot this robot does not have
    duplicate_name  a name given twice
    non_finite      a NaN or ±inf anywhere
    bad_quaternion  a base orientation that is not a unit quaternion (|‖q‖ − 1| > 1e-3)
    bad_mode        a mode the message type does not define

A rejected message decodes to a `Rejection(kind, detail)`; callers count and log it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from alma.robot.model import RobotModel
from alma.station.lcm.lcmtypes import controller_status_t, joint_command_t, robot_state_t

QUATERNION_TOLERANCE = 1e-3

STATE_MODES = (
    robot_state_t.MODE_WAITING,
    robot_state_t.MODE_COMMANDED,
    robot_state_t.MODE_DAMPING,
    robot_state_t.MODE_TIMEOUT_DAMPING,
)
COMMAND_MODES = (joint_command_t.MODE_TORQUE, joint_command_t.MODE_DAMPING)
GRIPPER_STATES = (joint_command_t.GRIPPER_CLOSED, joint_command_t.GRIPPER_OPEN)


@dataclass(frozen=True)
class Rejection:
    """Why a message was not used: `kind` is one of the module's kinds, `detail` says where."""

    kind: str
    detail: str


@dataclass(frozen=True)
class RobotState:
    """A validated state message in the robot's own vectors."""

    utime: int
    seq: int
    x: np.ndarray  # [q (nq); v (nv)], Drake's floating-base layout
    joint_torques: np.ndarray  # (n_joints,) in joint_names order
    foot_contacts: np.ndarray  # (n_legs,) 0/1 in model.legs order
    mode: int
    imu: np.ndarray = None  # (6,) [f_S; ω_S], the base IMU's raw sample
    has_base_estimate: bool = True  # x's base is the robot's own estimate (else identity, zero)


@dataclass(frozen=True)
class JointCommand:
    """A validated command in joint_names order."""

    utime: int
    state_utime: int
    seq: int
    mode: int
    torque: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    gripper: int = 0  # joint_command_t.GRIPPER_CLOSED / GRIPPER_OPEN


def damping_gains(model: RobotModel, kd_leg: float, kd_arm: float) -> np.ndarray:
    """Per-joint damping gains (joint_names order) of the safe modes."""
    return np.array([kd_arm if name in model.arm_joints else kd_leg for name in model.joint_names])


# --- robot state ------------------------------------------------------------------------


def state_message(
    model: RobotModel,
    utime: int,
    seq: int,
    x: np.ndarray,
    joint_torques: np.ndarray,
    foot_contacts: np.ndarray,
    mode: int,
    imu: np.ndarray | None = None,
    base_estimate: bool = True,
) -> robot_state_t:
    """A `robot_state_t` from the robot's vectors (joints and feet in the model's order): the
    raw sensors (`imu` [f_S; ω_S], zeros if None; the joints of `x`) and, if `base_estimate`,
    the base pose and twist of `x` as the robot's own estimate (else identity and zeros)."""
    x = np.asarray(x, float)
    q, v = x[: model.nq], x[model.nq :]
    msg = robot_state_t()
    msg.utime = int(utime)
    msg.seq = int(seq)
    imu = np.zeros(6) if imu is None else np.asarray(imu, float)
    msg.imu_specific_force = imu[:3].tolist()
    msg.imu_angular_rate = imu[3:6].tolist()
    msg.has_base_estimate = bool(base_estimate)
    if base_estimate:
        msg.base_orientation = q[0:4].tolist()
        msg.base_position = q[4:7].tolist()
        msg.base_angular_velocity = v[0:3].tolist()
        msg.base_linear_velocity = v[3:6].tolist()
    else:
        msg.base_orientation = [1.0, 0.0, 0.0, 0.0]
    msg.num_joints = model.n_joints
    msg.joint_name = list(model.joint_names)
    msg.joint_position = q[model.joint_q_indices].tolist()
    msg.joint_velocity = v[model.joint_v_indices].tolist()
    msg.joint_torque = np.asarray(joint_torques, float).tolist()
    msg.num_feet = len(model.legs)
    msg.foot_name = list(model.legs)
    msg.foot_contact = [bool(c) for c in foot_contacts]
    msg.mode = int(mode)
    return msg


def decode_state(msg: robot_state_t, model: RobotModel) -> RobotState | Rejection:
    """The robot's vectors from a state message, or why the message cannot be used."""
    problem = _check_named_arrays(
        msg.num_joints,
        msg.joint_name,
        model.joint_names,
        "joint",
        joint_position=msg.joint_position,
        joint_velocity=msg.joint_velocity,
        joint_torque=msg.joint_torque,
    ) or _check_named_arrays(
        msg.num_feet, msg.foot_name, model.legs, "foot", foot_contact=msg.foot_contact
    )
    if problem:
        return problem
    names = (
        "base_orientation",
        "base_position",
        "base_angular_velocity",
        "base_linear_velocity",
        "joint_position",
        "joint_velocity",
        "joint_torque",
        "imu_specific_force",
        "imu_angular_rate",
    )
    arrays = [np.asarray(getattr(msg, name), float) for name in names]
    for name, a in zip(names, arrays):
        if not np.all(np.isfinite(a)):
            return Rejection("non_finite", f"{name} has a non-finite value")
    quat, p, w, vb, qj, vj, tau, f_S, w_S = arrays
    if not msg.has_base_estimate:  # raw sensors only: the controller estimates the base
        quat, p, w, vb = np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3), np.zeros(3), np.zeros(3)
    if abs(np.linalg.norm(quat) - 1.0) > QUATERNION_TOLERANCE:
        return Rejection("bad_quaternion", f"base_orientation has norm {np.linalg.norm(quat):.6g}")
    if msg.mode not in STATE_MODES:
        return Rejection("bad_mode", f"mode {msg.mode} is not one of {STATE_MODES}")
    order = _order(msg.joint_name, model.joint_names)
    q = np.zeros(model.nq)
    v = np.zeros(model.nv)
    q[0:4] = quat / np.linalg.norm(quat)
    q[4:7] = p
    v[0:3] = w
    v[3:6] = vb
    q[model.joint_q_indices] = qj[order]
    v[model.joint_v_indices] = vj[order]
    contacts = np.asarray(msg.foot_contact, float)[_order(msg.foot_name, model.legs)]
    return RobotState(
        utime=int(msg.utime),
        seq=int(msg.seq),
        x=np.concatenate([q, v]),
        joint_torques=tau[order],
        foot_contacts=contacts,
        mode=int(msg.mode),
        imu=np.concatenate([f_S, w_S]),
        has_base_estimate=bool(msg.has_base_estimate),
    )


# --- joint command ----------------------------------------------------------------------


def command_message(
    model: RobotModel,
    utime: int,
    state_utime: int,
    seq: int,
    mode: int,
    torque: np.ndarray,
    kp: np.ndarray | None = None,
    kd: np.ndarray | None = None,
    position: np.ndarray | None = None,
    velocity: np.ndarray | None = None,
    gripper: int = 0,
) -> joint_command_t:
    """A `joint_command_t` in joint_names order; missing PD terms are zero (pure torque);
    `gripper`: `joint_command_t.GRIPPER_CLOSED` (0) or `GRIPPER_OPEN` (1)."""
    n = model.n_joints
    zero = np.zeros(n)
    msg = joint_command_t()
    msg.utime = int(utime)
    msg.state_utime = int(state_utime)
    msg.seq = int(seq)
    msg.mode = int(mode)
    msg.gripper = int(gripper)
    msg.num_joints = n
    msg.joint_name = list(model.joint_names)
    for name, values in (
        ("torque", torque),
        ("position", position),
        ("velocity", velocity),
        ("kp", kp),
        ("kd", kd),
    ):
        setattr(msg, name, (zero if values is None else np.asarray(values, float)).tolist())
    return msg


def decode_command(msg: joint_command_t, model: RobotModel) -> JointCommand | Rejection:
    """The command in joint_names order, or why it cannot be used. Every joint must be named."""
    fields = ("torque", "position", "velocity", "kp", "kd")
    problem = _check_named_arrays(
        msg.num_joints,
        msg.joint_name,
        model.joint_names,
        "joint",
        **{f: getattr(msg, f) for f in fields},
    )
    if problem:
        return problem
    values = {}
    order = _order(msg.joint_name, model.joint_names)
    for name in fields:
        a = np.asarray(getattr(msg, name), float)
        if not np.all(np.isfinite(a)):
            return Rejection("non_finite", f"{name} has a non-finite value")
        values[name] = a[order]
    if msg.mode not in COMMAND_MODES:
        return Rejection("bad_mode", f"mode {msg.mode} is not one of {COMMAND_MODES}")
    if msg.gripper not in GRIPPER_STATES:
        return Rejection("bad_mode", f"gripper {msg.gripper} is not one of {GRIPPER_STATES}")
    return JointCommand(
        int(msg.utime),
        int(msg.state_utime),
        int(msg.seq),
        int(msg.mode),
        **values,
        gripper=int(msg.gripper),
    )


# --- controller status --------------------------------------------------------------------


def status_message(
    utime: int,
    seq: int,
    mode: int,
    state_age: float,
    solve_status: int,
    solve_time: float,
    task_errors: dict[str, float],
    accepted: int,
    rejects: dict[str, int],
) -> controller_status_t:
    msg = controller_status_t()
    msg.utime = int(utime)
    msg.seq = int(seq)
    msg.mode = int(mode)
    msg.state_age = float(state_age)
    msg.solve_status = int(solve_status)
    msg.solve_time = float(solve_time)
    msg.num_tasks = len(task_errors)
    msg.task_name = list(task_errors)
    msg.task_error = [float(e) for e in task_errors.values()]
    msg.messages_accepted = int(accepted)
    msg.num_reject_kinds = len(rejects)
    msg.reject_kind = list(rejects)
    msg.reject_count = [int(c) for c in rejects.values()]
    return msg


# --- helpers ------------------------------------------------------------------------------


def _check_named_arrays(count: int, names, expected, what: str, **arrays) -> Rejection | None:
    if len(names) != count or any(len(a) != count for a in arrays.values()):
        return Rejection("wrong_size", f"{what} arrays disagree with num_{what}s = {count}")
    if len(set(names)) != len(names):
        return Rejection("duplicate_name", f"a {what} name is given twice")
    unknown = [n for n in names if n not in expected]
    if unknown:
        return Rejection("unknown_name", f"unknown {what} {unknown[0]!r}")
    if count != len(expected):
        return Rejection("wrong_size", f"{count} {what}s, the robot has {len(expected)}")
    return None


def _order(names, expected) -> np.ndarray | slice:
    """Index `o` such that `values[o]` is in `expected` order (names are a permutation)."""
    if tuple(names) == tuple(expected):
        return slice(None)
    where = {n: i for i, n in enumerate(names)}
    return np.array([where[n] for n in expected], dtype=int)
