"""The types the tasks of Table I are written against (`tasks`): where each block of
ξ = [u̇; λ] lives (`Layout`), what fixes the shape of every task in a tick (`Structure`), a
limb's floored Jacobian (`Limb`), the per-tick inputs (`Tick`), a task's rows inside its
level's arrays (`View`), a task's registry entry (`TaskSpec`) and its resolved gains
(`TaskContext`)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Callable, NamedTuple

import numpy as np

from alma.control.references import WbcReferences
from alma.control.terms import Terms
from alma.control.wbc_config import TaskGains, Wbc


@dataclass(frozen=True)
class Layout:
    """Where each block of ξ lives, for one contact configuration."""

    n_u: int
    stance: tuple[str, ...]  # stance legs, in λ order
    gripper_contact: bool

    @property
    def n_lambda(self) -> int:
        return 3 * len(self.stance) + (6 if self.gripper_contact else 0)

    @property
    def n(self) -> int:
        return self.n_u + self.n_lambda

    def foot(self, leg: str) -> slice:
        i = self.n_u + 3 * self.stance.index(leg)
        return slice(i, i + 3)

    @property
    def gripper(self) -> slice:
        i = self.n_u + 3 * len(self.stance)
        return slice(i, i + 6)


@dataclass(frozen=True)
class Structure:
    """What fixes the shape of every task this tick (the assembly is cached per Structure)."""

    L: Layout
    legs: tuple[str, ...]  # all legs, in the robot's order
    wrench_mode: bool  # the gripper wrench task replaces gripper motion tracking
    adaptation: bool  # torso orientation adaptation (eq. 3) on
    floored: tuple[int, ...]  # per limb (legs..., arm): number of floored singular directions

    # (cached: the fills read them every tick from the structure their assembly was built for)
    @cached_property
    def swing(self) -> tuple[int, ...]:
        return tuple(i for i, leg in enumerate(self.legs) if leg not in self.L.stance)

    @cached_property
    def stance_idx(self) -> tuple[int, ...]:
        return tuple(self.legs.index(leg) for leg in self.L.stance)


class Limb(NamedTuple):
    """A limb's end-effector Jacobian with its singular values floored (Sec. IV-C).

    J: (rows, nv); P: feedback scaling along floored directions (None: nothing floored);
    S: (V, w) floored right singular vectors and their damping weights (None: none)."""

    J: np.ndarray
    P: np.ndarray | None
    S: tuple | None


@dataclass
class Tick:
    """What the task fills of one tick read."""

    t: Terms
    r: WbcReferences
    J_s: np.ndarray  # (n_λ, nv) stacked contact Jacobians (support_jacobian)
    limbs: list  # Limb per limb: legs in order, then the arm
    tau_max: np.ndarray
    q_nominal: np.ndarray  # (18,) joint positions of the nominal pose
    cfg: Wbc
    v_max: np.ndarray | None = None  # (18,) the joint speed bound of `joint_speed_limits`
    arm_yield: float = 0.0  # 1: the arm yields this tick (rung b, `wbc_ladder`)


class View(NamedTuple):
    """A task's rows inside its level's arrays (basic slices: writes go to the level)."""

    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    d: np.ndarray


@dataclass(frozen=True)
class TaskSpec:
    name: str
    rows: Callable  # (Structure, limb_cols) -> (equality rows, inequality rows); (0, 0) = inactive
    fill: Callable  # (View, Tick, TaskContext) -> None, every tick
    init: Callable | None = None  # (View, Structure, TaskContext) -> None, once per structure


@dataclass(frozen=True)
class TaskContext:
    """Per structure and task: the robot facts and gains a fill needs (resolved once)."""

    S: Structure
    gains: TaskGains
    kp: np.ndarray | float
    kd: np.ndarray | float
    limb_cols: dict  # limb -> its joints' columns in u ("arm" and each leg)
    n_u: int
    mu: float = 0.0  # friction_cone: the pyramid's μ'
    free_cols: np.ndarray | None = None  # joint_damping: u columns of the free limbs
    f_min: float = 0.0  # friction_cone: the minimum normal force
