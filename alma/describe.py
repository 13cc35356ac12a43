"""`alma describe SCENARIO`: the scenario's control hierarchy, readable at a glance.

The WBC's levels (priority 1 first) with each task's weight inside its level and its PD gains,
then the behaviours feeding it (locomotion planner, gripper reference, walking behaviours) and
the station. Everything is read from the typed scenario: the hierarchy is data (YAML), this only
prints it.
"""

from __future__ import annotations

import dataclasses

from alma.control.joint_pd_config import JointPd
from alma.control.wbc_config import TaskGains, Wbc
from alma.scenario import Scenario

# The tasks that are constraints or carry no PD (their gains say nothing).
_NO_GAINS = frozenset(
    {
        "eom",
        "torque_limits",
        "friction_cone",
        "no_contact_motion",
        "gripper_wrench",
        "contact_wrench_min",
    }
)


def _numbers(values) -> str:
    values = [float(v) for v in values]
    if len(set(values)) == 1:
        return f"{values[0]:g}"
    return "[" + ", ".join(f"{v:g}" for v in values) + "]"


def _task_line(name: str, gains: TaskGains | None) -> str:
    if gains is None:
        return f"    {name}"
    text = f"    {name:<22} w={gains.weight:g}"
    if name not in _NO_GAINS:
        text += f"  kp={_numbers(gains.kp)}  kd={_numbers(gains.kd)}"
    return text


def describe_wbc(c: Wbc) -> list[str]:
    lines = [f"whole-body controller  {c.rate_hz:g} Hz, {c.solver}, over xi = [u_dot; lambda]"]
    for i, level in enumerate(c.levels, start=1):
        lines.append(f"  level {i}" + ("  (hard constraints)" if i == 1 else ""))
        lines += [_task_line(name, c.gains.get(name)) for name in level]
    lines.append(
        f"  friction mu={c.friction_coefficient:g}{' (inner pyramid)' if c.inner_pyramid else ''}, "
        f"min normal force {c.min_normal_force:g} N, sigma_min {c.sigma_min:g}, "
        f"torque clamp {'on' if c.torque_clamp else 'off'}"
    )
    if c.payload.enabled:
        lines.append(
            f"  payload identification until {c.payload.until_s:g} s (K_O {c.payload.observer_gain:g}/s)"
        )
    return lines


def _changed(config) -> str:
    """The fields of a config block that differ from its defaults (`defaults` when none do)."""
    default = type(config)()
    items = [
        f"{f.name}={getattr(config, f.name)!r}"
        for f in dataclasses.fields(config)
        if getattr(config, f.name) != getattr(default, f.name)
    ]
    return ", ".join(items) if items else "defaults"


def describe(s: Scenario) -> str:
    """The text `alma describe` prints."""
    lines = [
        f"{s.name}: {s.description}".rstrip(": "),
        f"duration {s.duration:g} s, backend {s.backend}",
    ]
    c = s.controller
    if isinstance(c, Wbc):
        lines += describe_wbc(c)
    elif isinstance(c, JointPd):
        lines.append(
            f"joint PD  {c.rate_hz:g} Hz, legs kp={c.kp_leg:g} kd={c.kd_leg:g}, arm "
            f"{c.arm_frequency_hz:g} Hz / zeta {c.arm_damping_ratio:g}"
            f"{', gravity compensation' if c.gravity_compensation else ''}"
        )
    else:
        lines.append(f"controller {type(c).__name__}")
    if s.locomotion is not None:
        loco = s.locomotion
        lines.append(
            f"locomotion planner  {loco.rate_hz:g} Hz, gait {loco.gait}, COM re-plan {loco.com_replan_hz:g} Hz, "
            f"horizon {loco.com_horizon:g} s, ZMP margin {loco.zmp_margin:g} m"
        )
        for cmd in loco.commands:
            lines.append(
                f"  t={cmd.t:g} s: v=({cmd.vx:g}, {cmd.vy:g}) m/s, yaw rate {cmd.yaw_rate:g} rad/s"
                + (f", gait {cmd.gait}" if cmd.gait else "")
            )
    elif not s.references.is_empty:
        lines.append("scripted references (`references:`)")
    for block in ("gripper", "contact_estimation", "force_walking", "door_opening", "human"):
        if getattr(s, block) is not None:
            lines.append(f"{block}: {_changed(getattr(s, block))}")
    objects = ", ".join(o.name for o in s.scene_objects)
    lines.append(
        f"station {s.backend}: plant step {s.plant.time_step:g} s"
        + (f", scene: {objects}" if objects else "")
    )
    return "\n".join(lines)
