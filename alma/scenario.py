"""Typed scenarios: dataclasses loaded from YAML with `pydrake.common.yaml.yaml_load_typed`.

A scenario says everything a run needs: plant and simulator configuration, ground friction,
the initial pose, scene objects from `models/`, duration, the controller (a tagged union:
`controller: !JointPd {...}`) and which outputs to write. Shipped scenarios live in
`alma/scenarios/*.yaml` and are addressed by name; any other YAML path works the same way.

A bad path, an unknown field or a wrong type raises `ScenarioError` whose message is one
line naming the file and the field.
"""

import dataclasses
import math
import typing
from dataclasses import dataclass, field
from pathlib import Path

from pydrake.common.yaml import yaml_dump, yaml_load, yaml_load_typed
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import SimulatorConfig

from alma.control.joint_pd_config import JointPd  # noqa: F401 - part of the scenario schema
from alma.control.reference_plan import ReferencePlan
from alma.control.wbc_config import TaskGains, Wbc  # noqa: F401 - part of the scenario schema
from alma.estimation.estimation_config import Estimation, Filter, TrueState  # noqa: F401
from alma.manipulation.config import (  # noqa: F401 - part of the scenario schema
    BoxDeliveryConfig,
    ContactEstimationConfig,
    DoorOpeningConfig,
    ForceWalkingConfig,
    GripperReferenceConfig,
    manipulation_problems,
)
from alma.planning.config import Locomotion, VelocityCommand  # noqa: F401 - part of the schema
from alma.scenario_base import (  # noqa: F401 - re-exported: part of the scenario's interface
    MODELS_DIR,
    ScenarioBuildError,
    ScenarioError,
    resolve_model_file,
)
from alma.scenario_checks import block_of, raw_shape_problems, scenario_problems
from alma.station.lcm.config import LcmConfig
from alma.station.sim.disturbances import Push
from alma.station.sim.door_model import DoorModel
from alma.station.sim.human import HumanPull
from alma.station.sim.sensing import Sensing

SCENARIO_DIR = Path(__file__).parent / "scenarios"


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
    # Grasping details (`grasp: true`). `grasp_frame`: a frame of the object the gripper frame G
    # is welded onto (default: the initial relative pose). `grasp_engage_distance` > 0: the weld
    # starts released and engages once G is within this distance (m) of `grasp_frame` (the
    # gripper closing on a handle) and within `grasp_engage_angle` (rad) of its orientation: the weld
    # snaps the rest, so keep both small. `grip_force_limit` > 0: the grip slips (the weld releases)
    # when the force it transmits exceeds this (N) — the object drops.
    grasp_frame: str = ""
    grasp_engage_distance: float = 0.0
    grasp_engage_angle: float = 0.1
    grip_force_limit: float = 0.0
    mass_kg: float = 0.0  # > 0: overrides the mass of the model's first link (inertia scaled)
    door: typing.Optional[DoorModel] = (
        None  # a parametric door (`file: door.sdf`): its geometry and hinge
    )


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
    simulator: SimulatorConfig = field(
        default_factory=lambda: SimulatorConfig(integration_scheme="runge_kutta2")
    )
    ground_friction: float = 0.8
    initial_pose: InitialPose = field(default_factory=InitialPose)
    scene_objects: list[SceneObject] = field(default_factory=list)
    controller: Controller = field(default_factory=JointPd)
    references: ReferencePlan = field(default_factory=ReferencePlan)  # scripted WBC references
    locomotion: typing.Optional[Locomotion] = None  # the locomotion planner (Sec. III)
    pushes: list[Push] = field(default_factory=list)  # sim-only disturbances on robot bodies
    sensing: Sensing = field(
        default_factory=Sensing
    )  # sim-only measurement noise and actuation latency
    # what the controllers read: `!Filter {...}` (the default: the state estimator on the raw IMU
    # and encoders, `alma/estimation/estimation_config.py`) or `!TrueState {}` (the station's
    # state, plus `sensing` noise: for debugging and A/B comparisons)
    estimation: Estimation = field(default_factory=Filter)
    # Manipulation (Sec. III-A, IV-A, V): the gripper reference, contact-force estimation from the
    # joint torques, force-triggered walking, door opening; `human` is a sim-only puller.
    gripper: typing.Optional[GripperReferenceConfig] = None
    contact_estimation: typing.Optional[ContactEstimationConfig] = None
    force_walking: typing.Optional[ForceWalkingConfig] = None
    door_opening: typing.Optional[DoorOpeningConfig] = None
    box_delivery: typing.Optional[BoxDeliveryConfig] = None  # pick up, carry, put down (Fig. 6)
    human: typing.Optional[HumanPull] = None
    outputs: Outputs = field(default_factory=Outputs)
    # Where the robot is: "sim" (a MultibodyPlant in this process) or "lcm" (over LCM, e.g. a
    # real robot's bridge or `alma robot-sim`); `lcm` configures the link (`station/lcm/config.py`).
    backend: str = "sim"
    lcm: LcmConfig = field(default_factory=LcmConfig)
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
        raise ScenarioError(
            f"{source}: a scenario is a mapping of fields, got {type(raw).__name__}"
        )
    shape = raw_shape_problems(Scenario, raw)
    if shape:
        raise ScenarioError(f"{source}: {shape[0][0]}: {shape[0][1]}")
    try:
        scenario = yaml_load_typed(schema=Scenario, data=text) if text.strip() else Scenario()
    except Exception as e:  # noqa: BLE001 - pinpoint the field below
        where, why = _locate(Scenario, raw, "")
        raise ScenarioError(f"{source}: {where or 'scenario'}: {why or _one_line(e)}") from None
    _check_values(scenario, source)
    return scenario


def _non_finite(value, path: str):
    """The first float anywhere in a scenario's dataclass tree that is NaN or ±inf."""
    if isinstance(value, float):
        return path if not math.isfinite(value) else None
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            bad = _non_finite(getattr(value, f.name), f"{path}.{f.name}" if path else f.name)
            if bad:
                return bad
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            bad = _non_finite(v, f"{path}[{i}]")
            if bad:
                return bad
    elif isinstance(value, dict):
        for k, v in value.items():
            bad = _non_finite(v, f"{path}.{k}")
            if bad:
                return bad
    return None


def _check_values(s: Scenario, source: str) -> None:
    bad = _non_finite(s, "")
    if bad:
        raise ScenarioError(f"{source}: {bad}: must be a finite number")
    problems = scenario_problems(s)  # types, lengths, signs, names, orderings (scenario_checks)
    if problems:
        where, why = problems[0]
        raise ScenarioError(f"{source}: {where}: {why}")
    if not s.duration > 0:
        problems.append(("duration", f"must be > 0, got {s.duration}"))
    if not 0 < s.ground_friction < 10:
        problems.append(("ground_friction", f"must be in (0, 10), got {s.ground_friction}"))
    if not s.plant.time_step > 0:
        problems.append(
            ("plant.time_step", f"must be > 0 (a discrete plant), got {s.plant.time_step}")
        )
    if not 0 < s.controller.rate_hz <= 10_000:
        problems.append(
            ("controller.rate_hz", f"must be in (0, 10000] Hz, got {s.controller.rate_hz}")
        )
    if isinstance(s.controller, Wbc):
        problems += s.controller.problems()
        if not 1 <= s.controller.abort_after_ticks <= 1000:
            problems.append(
                (
                    "controller.abort_after_ticks",
                    f"must be in [1, 1000], got {s.controller.abort_after_ticks}",
                )
            )
    if len(s.initial_pose.base_xy) != 2:
        problems.append(
            ("initial_pose.base_xy", f"needs 2 values, got {len(s.initial_pose.base_xy)}")
        )
    for i, obj in enumerate(s.scene_objects):
        if not obj.file:
            problems.append((f"scene_objects[{i}].file", "is required"))
        elif not resolve_model_file(obj.file).is_file():
            problems.append((f"scene_objects[{i}].file", f"no such model file {obj.file!r}"))
        if len(obj.xyz) != 3 or len(obj.rpy_deg) != 3:
            problems.append((f"scene_objects[{i}]", "xyz and rpy_deg need 3 values each"))
        if obj.relative_to not in ("world", "gripper"):
            problems.append(
                (
                    f"scene_objects[{i}].relative_to",
                    f"must be world or gripper, got {obj.relative_to!r}",
                )
            )
        if obj.attach not in ("free", "world", "gripper"):
            problems.append(
                (
                    f"scene_objects[{i}].attach",
                    f"must be free, world or gripper, got {obj.attach!r}",
                )
            )
        if obj.grasp and obj.attach == "gripper":
            problems.append(
                (
                    f"scene_objects[{i}].grasp",
                    "an object welded to the gripper cannot also be grasped",
                )
            )
    try:
        s.sensing.check()
    except ValueError as e:
        problems.append(("sensing", str(e).removeprefix("sensing.")))
    if s.backend not in ("sim", "lcm"):
        problems.append(("backend", f"must be sim or lcm, got {s.backend!r}"))
    problems += s.lcm.problems()
    if isinstance(s.estimation, Filter):
        problems += s.estimation.problems()
    elif s.backend == "lcm" and not s.lcm.robot_base_estimate:
        problems.append(
            (
                "estimation",
                "!TrueState over LCM reads the robot's own base estimate: set "
                "lcm.robot_base_estimate: true (or estimate it here: !Filter {})",
            )
        )
    if s.locomotion is not None and not s.references.is_empty:
        problems.append(
            ("locomotion", "cannot be combined with scripted `references` (both drive the WBC)")
        )
    if s.locomotion is not None and not isinstance(s.controller, Wbc):
        problems.append(("locomotion", "needs the whole-body controller (`controller: !Wbc`)"))

    problems += manipulation_problems(s)
    if any(
        getattr(s, b) is not None for b in ("gripper", "force_walking", "door_opening")
    ) and not isinstance(s.controller, Wbc):
        problems.append(
            (
                "gripper",
                "the manipulation blocks need the whole-body controller (`controller: !Wbc`)",
            )
        )
    if problems:
        where, why = problems[0]
        raise ScenarioError(f"{source}: {where}: {why}")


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
        inner = _dataclass_of(sub, value)
        if inner is not None and isinstance(value, dict):
            where, why = _locate(inner, {k: v for k, v in value.items() if k != "_tag"}, path)
            if why:
                return where, why
        item = _list_item_dataclass(sub)
        if item is not None and isinstance(value, list):
            for i, v in enumerate(value):
                where, why = _locate(item, v, f"{path}[{i}]")
                if why:
                    return where, why
        item = _dict_value_dataclass(sub)
        if item is not None and isinstance(value, dict):
            for k, v in value.items():
                where, why = _locate(item, v, f"{path}.{k}")
                if why:
                    return where, why
        default = getattr(defaults, key)
        wrapper = dataclasses.make_dataclass(
            "_Field", [("x", sub, field(default_factory=lambda d=default: d))]
        )
        try:
            yaml_load_typed(schema=wrapper, data=_dump({"x": value}))
        except Exception as e:  # noqa: BLE001
            return path, _one_line(e).replace("'x'", repr(key))
    return prefix, ""


def _dataclass_of(hint, value):
    """The dataclass a field's value is read as (`scenario_checks.block_of`: its own type, X of
    Optional[X], the union member its `!Tag` names, or the union's first when untagged, as
    Drake's loader reads it); None for a plain value or an unknown tag."""
    block = block_of(hint, value)
    return block if dataclasses.is_dataclass(block) else None


def _list_item_dataclass(hint):
    if typing.get_origin(hint) is list:
        (item,) = typing.get_args(hint) or (None,)
        return item if dataclasses.is_dataclass(item) else None
    return None


def _dict_value_dataclass(hint):
    if typing.get_origin(hint) is dict:
        args = typing.get_args(hint)
        return args[1] if len(args) == 2 and dataclasses.is_dataclass(args[1]) else None
    return None


def _dump(value) -> str:
    return yaml_dump(value)
