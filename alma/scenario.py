"""Typed scenarios: dataclasses loaded from YAML with `pydrake.common.yaml.yaml_load_typed`.

A scenario says everything a run needs: plant and simulator configuration, ground friction,
the initial pose, scene objects from `models/`, duration, the controller (a tagged union:
`controller: !JointPd {...}`) and which outputs to write. Shipped scenarios live in
`alma/scenarios/*.yaml` and are addressed by name; any other YAML path works the same way.

A bad path, an unknown field or a wrong type raises `ScenarioError` whose message is one
line naming the file and the field.
"""

import dataclasses
import typing
from dataclasses import dataclass, field
from pathlib import Path

from pydrake.common.yaml import yaml_load, yaml_load_typed
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import SimulatorConfig

from alma.control.reference_plan import ReferencePlan
from alma.planning.config import Locomotion, VelocityCommand  # noqa: F401 - part of the schema
from alma.station.disturbances import Push
from alma.control.wbc_config import TaskGains, Wbc  # noqa: F401 - part of the scenario schema

SCENARIO_DIR = Path(__file__).parent / "scenarios"
MODELS_DIR = Path(__file__).resolve().parents[1] / "models"


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message is one line: `file: field: problem`."""


def _default_plant_config() -> MultibodyPlantConfig:
    return MultibodyPlantConfig(
        time_step=0.001,
        discrete_contact_approximation="sap",
        contact_model="point",
        penetration_allowance=0.0005,
    )


@dataclass
class InitialPose:
    """Where the robot starts: the nominal (SRDF) pose unless overridden.

    `drop_height` is the gap (m) between the lowest foot sphere and the ground at t = 0.
    """

    base_xy: list[float] = field(default_factory=lambda: [0.0, 0.0])
    base_yaw: float = 0.0  # rad
    drop_height: float = 0.005
    joint_positions: dict[str, float] = field(default_factory=dict)  # overrides by joint name


@dataclass
class SceneObject:
    """A model file (SDFormat/URDF) from `models/` (or an absolute path) placed in the scene.

    `relative_to`: "world" (the pose is in W) or "gripper" (the pose is relative to the
    gripper frame G at the robot's initial pose). `attach`:
      - "free": a free body at that pose;
      - "world": welded to the world there (a fixed handle, a wall);
      - "gripper": welded to the gripper (a payload the controller does not know about).
    `grasp`: also a weld *constraint* gripper ↔ object at their initial relative pose (a grasp;
    `plant.SetConstraintActiveStatus` toggles it).
    """

    name: str = ""
    file: str = ""
    xyz: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    relative_to: str = "world"
    attach: str = "free"
    grasp: bool = False


@dataclass
class JointPd:
    """Joint-space PD about the nominal pose + gravity compensation through the stance feet.

    τ = Kp (q_j* − q_j) − Kd q̇_j + τ_g,  τ_g = g_j − J_c,jᵀ λ_g,  J_c,bᵀ λ_g = g_b (min-norm λ_g).
    Leg gains are given directly (the legs carry the body); arm gains follow from a natural
    frequency and damping ratio on each joint's own inertia M_ii at the nominal pose
    (Kp = M_ii ω², Kd = 2ζω M_ii), which keeps the light wrist stable at the sample rate.
    """

    rate_hz: float = 400.0
    kp_leg: float = 300.0
    kd_leg: float = 8.0
    arm_frequency_hz: float = 6.0
    arm_damping_ratio: float = 0.9
    gravity_compensation: bool = True


@dataclass
class PassiveController:
    """Zero torques (the robot collapses): a baseline for tests and benchmarks."""

    rate_hz: float = 400.0


Controller = typing.Union[JointPd, Wbc, PassiveController]


@dataclass
class Outputs:
    """What `alma run` writes into the output folder (`--out`)."""

    record: bool = True  # replay.html (Meshcat StaticHtml)
    metrics: bool = True  # metrics.json
    diagram: bool = True  # <name>.svg / .dot
    record_fps: float = 32.0
    camera_position: list[float] = field(default_factory=lambda: [1.25, -1.45, 0.95])  # m, world
    camera_target: list[float] = field(default_factory=lambda: [0.15, 0.0, 0.4])


@dataclass
class Scenario:
    name: str = ""
    description: str = ""
    duration: float = 10.0
    plant: MultibodyPlantConfig = field(default_factory=_default_plant_config)
    simulator: SimulatorConfig = field(default_factory=lambda: SimulatorConfig(integration_scheme="runge_kutta2"))
    ground_friction: float = 0.8
    initial_pose: InitialPose = field(default_factory=InitialPose)
    scene_objects: list[SceneObject] = field(default_factory=list)
    controller: Controller = field(default_factory=JointPd)
    references: ReferencePlan = field(default_factory=ReferencePlan)  # scripted WBC references
    locomotion: typing.Optional[Locomotion] = None  # the locomotion planner (Sec. III)
    pushes: list[Push] = field(default_factory=list)  # sim-only disturbances on robot bodies
    outputs: Outputs = field(default_factory=Outputs)
    # Acceptance thresholds for `fell` in metrics.
    fall_height_fraction: float = 0.6  # base below this fraction of the nominal height
    fall_tilt_rad: float = 0.8


def shipped_scenarios() -> dict[str, Path]:
    return {p.stem: p for p in sorted(SCENARIO_DIR.glob("*.yaml"))}


def resolve_scenario_path(name_or_path: str) -> Path:
    """A shipped scenario's name, or a path to a YAML file."""
    shipped = shipped_scenarios()
    if name_or_path in shipped:
        return shipped[name_or_path]
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or path.exists():
        if not path.is_file():
            raise ScenarioError(f"{path}: no such scenario file")
        return path
    raise ScenarioError(
        f"{name_or_path}: not a shipped scenario ({', '.join(shipped) or 'none'}) nor a YAML path"
    )


def load_scenario(name_or_path: str) -> Scenario:
    """Loads a shipped scenario by name, or any YAML file by path."""
    path = resolve_scenario_path(name_or_path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ScenarioError(f"{path}: cannot read: {e.strerror}") from None
    scenario = load_scenario_text(text, source=str(path))
    if not scenario.name:
        scenario.name = path.stem
    return scenario


def load_scenario_text(text: str, source: str = "<string>") -> Scenario:
    try:
        raw = yaml_load(data=text) if text.strip() else {}
    except Exception as e:  # noqa: BLE001 - the YAML parser's own errors
        raise ScenarioError(f"{source}: invalid YAML: {_one_line(e)}") from None
    if not isinstance(raw, dict):
        raise ScenarioError(f"{source}: a scenario is a mapping of fields, got {type(raw).__name__}")
    try:
        scenario = yaml_load_typed(schema=Scenario, data=text) if text.strip() else Scenario()
    except Exception as e:  # noqa: BLE001 - pinpoint the field below
        where, why = _locate(Scenario, raw, "")
        raise ScenarioError(f"{source}: {where or 'scenario'}: {why or _one_line(e)}") from None
    _check_values(scenario, source)
    return scenario


def _check_values(s: Scenario, source: str) -> None:
    problems = []
    if not s.duration > 0:
        problems.append(("duration", f"must be > 0, got {s.duration}"))
    if not 0 < s.ground_friction < 10:
        problems.append(("ground_friction", f"must be in (0, 10), got {s.ground_friction}"))
    if not s.plant.time_step > 0:
        problems.append(("plant.time_step", f"must be > 0 (a discrete plant), got {s.plant.time_step}"))
    if not s.controller.rate_hz > 0:
        problems.append(("controller.rate_hz", f"must be > 0, got {s.controller.rate_hz}"))
    if len(s.initial_pose.base_xy) != 2:
        problems.append(("initial_pose.base_xy", f"needs 2 values, got {len(s.initial_pose.base_xy)}"))
    for i, obj in enumerate(s.scene_objects):
        if not obj.file:
            problems.append((f"scene_objects[{i}].file", "is required"))
        elif not resolve_model_file(obj.file).is_file():
            problems.append((f"scene_objects[{i}].file", f"no such model file {obj.file!r}"))
        if len(obj.xyz) != 3 or len(obj.rpy_deg) != 3:
            problems.append((f"scene_objects[{i}]", "xyz and rpy_deg need 3 values each"))
        if obj.relative_to not in ("world", "gripper"):
            problems.append((f"scene_objects[{i}].relative_to", f"must be world or gripper, got {obj.relative_to!r}"))
        if obj.attach not in ("free", "world", "gripper"):
            problems.append((f"scene_objects[{i}].attach", f"must be free, world or gripper, got {obj.attach!r}"))
        if obj.grasp and obj.attach == "gripper":
            problems.append((f"scene_objects[{i}].grasp", "an object welded to the gripper cannot also be grasped"))
    if s.locomotion is not None and not s.references.is_empty:
        problems.append(("locomotion", "cannot be combined with scripted `references` (both drive the WBC)"))
    if s.locomotion is not None and not isinstance(s.controller, Wbc):
        problems.append(("locomotion", "needs the whole-body controller (`controller: !Wbc`)"))
    if problems:
        where, why = problems[0]
        raise ScenarioError(f"{source}: {where}: {why}")


def resolve_model_file(file: str) -> Path:
    path = Path(file)
    return path if path.is_absolute() else MODELS_DIR / path


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split())


def _locate(schema, raw, prefix: str) -> tuple[str, str]:
    """Finds the deepest field of `raw` that does not fit `schema` (a dataclass)."""
    if not dataclasses.is_dataclass(schema) or not isinstance(raw, dict):
        return prefix, ""
    hints = typing.get_type_hints(schema)
    defaults = schema()
    for key, value in raw.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if key not in hints:
            return path, f"unknown field (known: {', '.join(hints)})"
        sub = hints[key]
        if dataclasses.is_dataclass(sub) and isinstance(value, dict):
            where, why = _locate(sub, value, path)
            if why:
                return where, why
        default = getattr(defaults, key)
        wrapper = dataclasses.make_dataclass("_Field", [("x", sub, field(default_factory=lambda: default))])
        try:
            yaml_load_typed(schema=wrapper, data=_dump({"x": value}))
        except Exception as e:  # noqa: BLE001
            return path, _one_line(e).replace("'x'", repr(key))
    return prefix, ""


def _dump(value) -> str:
    from pydrake.common.yaml import yaml_dump

    return yaml_dump(value)
