"""A scenario's names and blocks, checked against the registries when it is loaded.

Part of `scenario_checks` (which says the rules): tasks in `controller.levels` and
`controller.gains` against the WBC's registry (`wbc_config.TASK_NAMES`) and each gain's length
against its task's rows, gaits against the planner's (`gait.STANDARD_LIFTOFF_PHASES` and
`stand`), QP solvers against the back-ends, joints and bodies against the robot model, Drake's
contact and integrator settings against Drake's own lists, and blocks that need another block.
"""

from __future__ import annotations

import math

from pydrake.systems.analysis import GetIntegrationSchemes

from alma.common.qp import BACKENDS
from alma.control.wbc_config import TASK_NAMES, Wbc
from alma.planning.gait import STANDARD_LIFTOFF_PHASES
from alma.robot.model import load_robot_model

Problem = tuple[str, str]

# rows a task's gain vector spans: a gain has 1 value or this many
GAIN_ROWS = {
    "com_xy": 2,
    "torso_height": 1,
    "torso_orientation": 3,
    "swing_foot": 3,
    "torso_adaptation": 3,
    "gripper_motion": 6,
    "gripper_wrench": 6,
}


def block_problems(s) -> list[Problem]:
    """Blocks that need another one."""

    if not s.references.is_empty and not isinstance(s.controller, Wbc):
        return [
            (
                "references",
                "scripted references drive the whole-body controller (`controller: !Wbc`)",
            )
        ]
    return []


def name_problems(s) -> list[Problem]:
    """Names against the registries (the WBC's tasks, the gaits, the solvers, the robot)."""

    out: list[Problem] = []
    gaits = tuple(dict.fromkeys(("stand", *STANDARD_LIFTOFF_PHASES)))

    def name(field: str, value: str, known, allow_empty: bool = False, what: str = "name"):
        if not (allow_empty and value == "") and value not in known:
            out.append((field, f"unknown {what} {value!r} (known: {', '.join(known)})"))

    c = s.controller
    if isinstance(c, Wbc):
        name("controller.solver", c.solver, tuple(BACKENDS), what="QP solver")
        seen: set = set()
        for i, level in enumerate(c.levels):
            if not level:
                out.append((f"controller.levels[{i}]", "a priority level needs at least one task"))
            for j, task in enumerate(level):
                name(f"controller.levels[{i}][{j}]", task, TASK_NAMES, what="task")
                if task in seen:
                    out.append(
                        (f"controller.levels[{i}][{j}]", f"task {task!r} appears in two places")
                    )
                seen.add(task)
        for task, g in c.gains.items():
            name(f"controller.gains.{task}", task, TASK_NAMES, what="task")
            rows = GAIN_ROWS.get(task, 1)
            for key in ("kp", "kd"):
                n = len(getattr(g, key))
                if n not in (1, rows):
                    allowed = "1 value" if rows == 1 else f"1 or {rows} values"
                    out.append(
                        (
                            f"controller.gains.{task}.{key}",
                            f"needs {allowed} (the task's rows), got {n}",
                        )
                    )
    loco = s.locomotion
    if loco is not None:
        name("locomotion.gait", loco.gait, gaits, what="gait")
        name("locomotion.solver", loco.solver, tuple(BACKENDS), what="QP solver")
        for i, cmd in enumerate(loco.commands):
            name(f"locomotion.commands[{i}].gait", cmd.gait, gaits, allow_empty=True, what="gait")
        for g in loco.gaits:
            name(f"locomotion.gaits.{g}", g, gaits, what="gait")
    for block in ("force_walking", "door_opening"):
        cfg = getattr(s, block)
        if cfg is not None:
            name(f"{block}.walk_gait", cfg.walk_gait, gaits, what="gait")
            name(f"{block}.stand_gait", cfg.stand_gait, gaits, what="gait")
    out += robot_name_problems(s)
    return out


def robot_name_problems(s) -> list[Problem]:
    if not s.initial_pose.joint_positions and not s.pushes:
        return []

    plant, _, model = load_robot_model()
    out: list[Problem] = []
    for joint in s.initial_pose.joint_positions:
        if joint not in model.joint_names:
            out.append(
                (f"initial_pose.joint_positions.{joint}", f"no joint named {joint!r} in the robot")
            )
    for i, push in enumerate(s.pushes):
        if not plant.HasBodyNamed(push.body):
            out.append((f"pushes[{i}].body", f"no body named {push.body!r} in the robot"))
    return out


def drake_config_problems(s) -> list[Problem]:
    """Drake's own settings (MultibodyPlantConfig, SimulatorConfig) against Drake's lists."""

    out: list[Problem] = []
    p = s.plant
    approximations = ("", "tamsi", "sap", "similar", "lagged")
    if p.discrete_contact_approximation not in approximations:
        out.append(
            (
                "plant.discrete_contact_approximation",
                f"must be one of {', '.join(a or '(empty)' for a in approximations)}, "
                f"got {p.discrete_contact_approximation!r}",
            )
        )
    models = ("point", "hydroelastic", "hydroelastic_with_fallback")
    if p.contact_model not in models:
        out.append(
            ("plant.contact_model", f"must be one of {', '.join(models)}, got {p.contact_model!r}")
        )
    for key in ("penetration_allowance", "stiction_tolerance"):
        if not getattr(p, key) > 0:
            out.append((f"plant.{key}", f"must be > 0, got {getattr(p, key)}"))
    sim = s.simulator
    schemes = tuple(GetIntegrationSchemes())
    if sim.integration_scheme not in schemes:
        out.append(
            (
                "simulator.integration_scheme",
                f"must be one of {', '.join(schemes)}, got {sim.integration_scheme!r}",
            )
        )
    for key in ("max_step_size", "accuracy"):
        v = getattr(sim, key)
        if not (math.isfinite(v) and v > 0):
            out.append((f"simulator.{key}", f"must be > 0, got {v}"))
    if not sim.target_realtime_rate >= 0:
        out.append(
            ("simulator.target_realtime_rate", f"must be >= 0, got {sim.target_realtime_rate}")
        )
    return out


def registry_problems(s) -> list[Problem]:
    """Every name and block problem of a loaded `Scenario`."""
    return block_problems(s) + name_problems(s) + drake_config_problems(s)
