"""What a scenario says, checked when it is loaded: types, vector lengths, signs, names, orderings.

`scenario_problems(s)` walks the loaded dataclass tree and returns ``(field, problem)`` pairs,
the field written as in the YAML (``locomotion.commands[2].t``). `load_scenario` reports the
first as one line, ``file: field: problem`` (exit 2 from the command line). The rules are
generic where the schema says enough, and named here where it does not:

- **Types.** A value whose type is not its field's (a tagged union given a bare string, a
  list given a mapping) is reported before anything reads it.
- **Lengths.** A vector field whose default has n entries (a position's 3, a wrench's 6, a
  planar offset's 2) takes exactly n. A task's gain (`kp`, `kd`) has one value or one per row
  of the task (`GAIN_ROWS`).
- **Signs and ranges.** Every scalar number is ≥ 0 except the signed ones (`SIGNED`: velocity
  commands, yaw angles, a spring's reference, the model mass error); rates, time constants
  and durations are > 0 (`POSITIVE`); fractions are in [0, 1] (`FRACTIONS`); sizes that set how
  much work a tick does are bounded (`UPPER`), so a typo cannot make a run hang; a scene object
  lies within 100 m of W, or 2 m of the gripper.
- **Names.** Tasks in `controller.levels` and `controller.gains` against the WBC's registry,
  gaits against the planner's, QP solvers against the back-ends, joints and bodies against the
  robot model, modes and frames against their few values, Drake's contact and integrator
  settings against Drake's own lists.
- **Orderings.** Times of schedules (velocity commands, wrench phases, a human's path) never
  decrease, and those of waypoint splines increase (at least two points); a sinusoid's window
  starts before it ends.
"""

from __future__ import annotations

import dataclasses
import math
import typing

from alma.scenario_names import registry_problems

Problem = tuple[str, str]

# (class name, field) of scalars that may be negative
SIGNED = {
    ("InitialPose", "base_yaw"),
    ("VelocityCommand", "vx"),
    ("VelocityCommand", "vy"),
    ("VelocityCommand", "yaw_rate"),
    ("DoorModel", "spring_reference"),
    ("DoorModel", "handle_spring_reference"),
    ("DoorOpeningConfig", "walk_lateral_speed"),
    ("Wbc", "model_mass_error"),
}
# scalars that must be > 0 (they divide, or set a period)
POSITIVE = {
    ("Scenario", "duration"),
    ("Push", "duration"),
    ("Locomotion", "com_horizon"),
    ("Locomotion", "swing_apex_height"),
    ("GaitParameters", "cycle_time"),
    ("GaitParameters", "duty_factor"),
    ("HumanPull", "time_constant"),
    ("PayloadCompensation", "time_constant_s"),
    ("ForceWalkingConfig", "force_time_constant"),
    ("ForceWalkingConfig", "max_speed"),
    ("ForceWalkingConfig", "max_acceleration"),
    ("DoorOpeningConfig", "measurement_time_constant"),
    ("DoorOpeningConfig", "servo_time_constant"),
    ("DoorModel", "width"),
    ("DoorModel", "height"),
    ("DoorModel", "thickness"),
    ("DoorModel", "leaf_mass"),
    ("Outputs", "record_fps"),
    ("Wbc", "friction_coefficient"),
    ("EarlyTouchdown", "confirm_ticks"),
    ("ReachLimit", "horizon"),
}
# scalars in [0, 1]
FRACTIONS = {
    ("GaitParameters", "duty_factor"),
    ("EarlyTouchdown", "min_phase"),
    ("Scenario", "fall_height_fraction"),
}
# upper bounds of what sets a tick's work or a run's length
UPPER = {
    ("Locomotion", "com_horizon"): 5.0,  # s of COM plan
    ("GaitParameters", "cycle_time"): 10.0,  # s
    ("GaitParameters", "lead_in"): 10.0,  # s
    ("Outputs", "record_fps"): 240.0,
    ("Wbc", "abort_after_ticks"): 1000,
    ("EarlyTouchdown", "confirm_ticks"): 100,
    ("Sensing", "latency_ticks"): 100,
}
MAX_OFFSET_M = (
    100.0,
    2.0,
)  # a scene object from W, from the gripper (a payload 1 km away breaks M)
MAX_RATE_HZ = 10_000.0  # every `*rate_hz` rate (a controller at 1 GHz would never finish a run)
# schedules whose `t` must not decrease: (class name, list field)
SCHEDULES = {
    ("Locomotion", "commands"),
    ("ReferencePlan", "gripper_waypoints"),
    ("ReferencePlan", "gripper_phases"),
    ("GripperReferenceConfig", "waypoints"),
    ("HumanPull", "path"),
}
# schedules interpolated through their points (C² cubics): times strictly increase, ≥ 2 points
WAYPOINTS = {("ReferencePlan", "gripper_waypoints"), ("GripperReferenceConfig", "waypoints")}
SINUSOIDS = (
    "com",
    "torso_height",
    "torso_rpy",
    "gripper_position",
    "gripper_rpy",
)  # ReferencePlan's
CHOICES = {
    ("Wbc", "gripper_mode"): ("motion", "wrench"),
    ("WrenchPhase", "mode"): ("motion", "wrench"),
    ("DoorModel", "hinge"): ("left", "right"),
    ("SceneObject", "relative_to"): ("world", "gripper"),
    ("SceneObject", "attach"): ("free", "world", "gripper"),
}


def scenario_problems(s) -> list[Problem]:
    """Every problem found in a loaded `Scenario` (type problems first: nothing below reads a
    value of the wrong type)."""
    types = list(_type_problems(s, ""))
    if types:
        return types
    out = list(_value_problems(s, ""))
    out += registry_problems(s)
    return out


def raw_shape_problems(schema, raw, path: str = "") -> list[Problem]:
    """Before the typed load: a block (a dataclass field, a list of them, a tagged union) given a
    scalar or a list where a mapping belongs, or the reverse. (Drake's loader would report the
    value alone, or read a bare string into a union's first member.)"""
    if not (dataclasses.is_dataclass(schema) and isinstance(raw, dict)):
        return []
    hints = _hints(schema)
    for key, value in raw.items():
        if key == "_tag" or key not in hints:
            continue  # unknown fields: the typed load names them
        p, hint = _join(path, str(key)), hints[key]
        tag = value.get("_tag") if isinstance(value, dict) else None
        members = [a for a in typing.get_args(hint) if dataclasses.is_dataclass(a)]
        if tag is not None and len(members) > 1 and tag not in [f"!{a.__name__}" for a in members]:
            known = ", ".join(f"!{a.__name__}" for a in members)
            return [(p, f"unknown type {tag} (known: {known})")]
        block = block_of(hint, value)
        if block is not None:
            if value is None and _optional(hint):
                continue
            if not isinstance(value, dict):
                return [(p, f"expected a mapping ({_type_name(hint)}), got {_describe(value)}")]
            found = raw_shape_problems(block, value, p)
            if found:
                return found
        origin, args = typing.get_origin(hint), typing.get_args(hint)
        item = args[-1] if args and origin in (list, dict) else None
        if item is not None and dataclasses.is_dataclass(item):
            expected = list if origin is list else dict
            if not isinstance(value, expected):
                what = "a list" if expected is list else "a mapping"
                return [(p, f"expected {what} of {item.__name__} mappings, got {_describe(value)}")]
            items = enumerate(value) if expected is list else value.items()
            for k, v in items:
                sub = f"{p}[{k}]" if expected is list else f"{p}.{k}"
                if not isinstance(v, dict):
                    return [(sub, f"expected a mapping ({item.__name__}), got {_describe(v)}")]
                found = raw_shape_problems(item, v, sub)
                if found:
                    return found
    return []


def _optional(hint) -> bool:
    return typing.get_origin(hint) is typing.Union and type(None) in typing.get_args(hint)


def block_of(hint, value):
    """The dataclass a field's value is read as (its own type, X of Optional[X], or the union
    member its `!Tag` names; a union with no tag given: the union itself)."""
    if dataclasses.is_dataclass(hint):
        return hint
    if typing.get_origin(hint) is typing.Union:
        members = [a for a in typing.get_args(hint) if dataclasses.is_dataclass(a)]
        if not members:
            return None
        tag = value.get("_tag") if isinstance(value, dict) else None
        for a in members:
            if tag == f"!{a.__name__}":
                return a
        return members[0] if len(members) == 1 or tag is None else typing.Any
    return None


def _hints(cls) -> dict:
    return typing.get_type_hints(cls)


def _is_dataclass_value(v) -> bool:
    return dataclasses.is_dataclass(v) and not isinstance(v, type)


def _conforms(value, hint) -> bool:
    origin = typing.get_origin(hint)
    if hint is typing.Any:
        return True
    if origin is typing.Union:
        return any(_conforms(value, a) for a in typing.get_args(hint))
    if hint is type(None):
        return value is None
    if origin is list:
        (item,) = typing.get_args(hint) or (typing.Any,)
        return isinstance(value, list) and all(_conforms(v, item) for v in value)
    if origin is dict:
        k, v = typing.get_args(hint) or (typing.Any, typing.Any)
        return isinstance(value, dict) and all(
            _conforms(a, k) and _conforms(b, v) for a, b in value.items()
        )
    if hint is float:
        return isinstance(value, (float, int)) and not isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if isinstance(hint, type):
        return isinstance(value, hint)
    return True


def _type_name(hint) -> str:
    if typing.get_origin(hint) is typing.Union:
        names = [_type_name(a) for a in typing.get_args(hint) if a is not type(None)]
        return " or ".join(f"!{n}" if n[0].isupper() else n for n in names)
    return getattr(hint, "__name__", str(hint))


def _type_problems(value, path: str):
    if not _is_dataclass_value(value):
        return
    hints = _hints(type(value))
    for f in dataclasses.fields(value):
        v, hint, p = getattr(value, f.name), hints[f.name], _join(path, f.name)
        if not _conforms(v, hint):
            yield p, f"expected {_type_name(hint)}, got {_describe(v)}"
            return
        for sub, sp in _children(v, p):
            yield from _type_problems(sub, sp)


def _children(v, path: str):
    if _is_dataclass_value(v):
        yield v, path
    elif isinstance(v, list):
        for i, x in enumerate(v):
            yield x, f"{path}[{i}]"
    elif isinstance(v, dict):
        for k, x in v.items():
            yield x, f"{path}.{k}"


def _describe(v) -> str:
    if _is_dataclass_value(v):
        return f"!{type(v).__name__}"
    text = repr(v)
    return f"{type(v).__name__} {text if len(text) <= 40 else text[:37] + '...'}"


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


def _value_problems(value, path: str):
    """Lengths, signs, ranges and orderings, generically over the dataclass tree."""
    if not _is_dataclass_value(value):
        return
    cls = type(value).__name__
    defaults = _defaults(type(value))
    for f in dataclasses.fields(value):
        v, p, key = getattr(value, f.name), _join(path, f.name), (cls, f.name)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            why = _scalar_problem(key, f.name, v)
            if why:
                yield p, why
        elif isinstance(v, list):
            d = getattr(defaults, f.name, None) if defaults is not None else None
            fixed = isinstance(d, list) and d and all(isinstance(x, (int, float)) for x in d)
            if fixed and cls not in ("TaskGains", "Sinusoid") and len(v) != len(d):
                yield p, f"needs {len(d)} values, got {len(v)}"
            if key in SCHEDULES:
                times = [getattr(x, "t", 0.0) for x in v]
                strict = key in WAYPOINTS
                for i in range(1, len(times)):
                    if times[i] < times[i - 1] or (strict and times[i] == times[i - 1]):
                        order = "increase" if strict else "not decrease"
                        yield (
                            p,
                            f"times must {order} (item {i} at t = {times[i]} after {times[i - 1]})",
                        )
                        break
                if strict and len(v) == 1:
                    yield p, "needs at least 2 waypoints (or none)"
            if cls == "ReferencePlan" and f.name in SINUSOIDS:  # the offset's 3 (torso height: 1)
                lengths = (1, 3) if f.name == "torso_height" else (3,)
                for i, sine in enumerate(v):
                    for vec in ("amplitude", "phase_deg"):
                        n = len(getattr(sine, vec))
                        if n not in lengths:
                            want = " or ".join(map(str, lengths))
                            yield f"{p}[{i}].{vec}", f"needs {want} values, got {n}"
        if key in CHOICES and v not in CHOICES[key]:
            yield p, f"must be one of {', '.join(CHOICES[key])}, got {v!r}"
        for sub, sp in _children(v, p):
            yield from _value_problems(sub, sp)
    if cls == "Sinusoid" and not value.t_start <= value.t_end:
        yield _join(path, "t_end"), f"must be >= t_start ({value.t_start}), got {value.t_end}"
    if cls == "SceneObject" and len(value.xyz) == 3:
        reach = MAX_OFFSET_M[value.relative_to == "gripper"]
        if math.hypot(*value.xyz) > reach:
            yield (
                _join(path, "xyz"),
                f"is {math.hypot(*value.xyz):.3g} m from its frame (at most {reach:g} m)",
            )
    if cls == "DoorOpeningConfig" and value.force_min > value.force_max:
        yield (
            _join(path, "force_max"),
            f"must be >= force_min ({value.force_min}), got {value.force_max}",
        )


def _defaults(cls):
    try:
        return cls()
    except TypeError:
        return None


def _scalar_problem(key, name: str, v) -> str | None:
    if key in SIGNED:
        return None
    if name.endswith("rate_hz") or name == "com_replan_hz":
        lo = 0.0 if key == ("ContactEstimationConfig", "rate_hz") else None  # 0: every plant step
        if lo is None and not 0 < v <= MAX_RATE_HZ:
            return f"must be in (0, {MAX_RATE_HZ:g}] Hz, got {v}"
        if not 0 <= v <= MAX_RATE_HZ:
            return f"must be in [0, {MAX_RATE_HZ:g}] Hz, got {v}"
        return None
    if key in POSITIVE and not v > 0:
        return f"must be > 0, got {v}"
    if v < 0:
        return f"must be >= 0, got {v}"
    if key in FRACTIONS and v > 1:
        return f"must be in [0, 1], got {v}"
    if key in UPPER and v > UPPER[key]:
        return f"must be <= {UPPER[key]}, got {v}"
    return None
