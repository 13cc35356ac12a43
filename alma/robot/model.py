"""`RobotModel`: the one place that holds the robot's facts.

Frames, joint order, index maps into q, v and the actuation vector, limits, mass and the
nominal standing pose are all read from the converted upstream description (URDF + SRDF),
never typed in. Drake's floating-base conventions apply to the robot's own (model instance) vectors, which is
what the station's `estimated_state` port carries, whatever else the plant holds:

    q = [q_WB (w, x, y, z), p_WB (3), q_j (18)]            nq = 25
    v = [ω_WB expressed in W (3), v_WB in W (3), q̇_j (18)]  nv = 24

The paper's u = [ᴵv_B; ᴮω_IB; q̇_j] differs only in the order and frame of the base twist;
`joint_names` is the order of q_j, q̇_j and of the 18 actuated torques τ alike.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from alma.robot.convert import ensure_model
from alma.robot.upstream import locate, read_group_state


@dataclass(frozen=True)
class RobotModel:
    urdf: Path
    base_body: str
    legs: tuple[str, ...]  # "LF", "RF", "LH", "RH"
    foot_frames: dict[str, str]  # leg -> foot frame (contact point at the sphere centre)
    foot_radius: float
    foot_sphere_center: tuple[float, float, float]  # in the foot frame: the WBC's contact point
    leg_joints: dict[str, tuple[str, ...]]
    arm_joints: tuple[str, ...]
    gripper_frame: str
    shoulder_frame: str  # the arm's mounting point S on the base
    joint_names: tuple[str, ...]  # order of q_j, q̇_j and τ
    q_start: dict[str, int] = field(repr=False)  # joint -> index in q
    v_start: dict[str, int] = field(repr=False)  # joint -> index in v
    actuator_index: dict[str, int] = field(repr=False)  # joint -> index in the actuation vector
    q_lower: np.ndarray = field(repr=False)
    q_upper: np.ndarray = field(repr=False)
    v_limit: np.ndarray = field(repr=False)
    effort_limit: np.ndarray = field(repr=False)
    total_mass: float = 0.0
    q_nominal: np.ndarray = field(default=None, repr=False)  # (nq,) SRDF standing pose, arm up
    nq: int = 25
    nv: int = 24

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def joint_q_indices(self) -> np.ndarray:
        return np.array([self.q_start[j] for j in self.joint_names])

    @property
    def joint_v_indices(self) -> np.ndarray:
        return np.array([self.v_start[j] for j in self.joint_names])

    @property
    def nominal_joint_positions(self) -> np.ndarray:
        return self.q_nominal[self.joint_q_indices]

    @property
    def nominal_base_height(self) -> float:
        return float(self.q_nominal[6])

    @classmethod
    def from_plant(cls, plant, instance, urdf: Path) -> RobotModel:
        """Reads the facts from a finalized plant holding the converted robot as `instance`."""
        chains = _srdf_chains(locate().srdf)
        legs = tuple(sorted((g[:2].upper() for g in chains if g.endswith("_leg")), key=_leg_order))
        foot_frames = {leg: chains[f"{leg.lower()}_leg"][1] for leg in legs}
        gripper = chains["arm"][1]
        joints = [plant.get_joint(j) for j in plant.GetJointIndices(instance)]
        actuated = {}
        for a in plant.GetJointActuatorIndices(instance):
            act = plant.get_joint_actuator(a)
            actuated[act.joint().name()] = act
        movable = [j for j in joints if j.num_velocities() == 1 and j.name() in actuated]
        movable.sort(key=lambda j: j.velocity_start())
        names = tuple(j.name() for j in movable)
        leg_joints = {leg: tuple(n for n in names if n.startswith(leg + "_")) for leg in legs}
        arm_joints = tuple(n for n in names if not any(n in js for js in leg_joints.values()))
        shoulder = (
            plant.get_joint(plant.GetJointByName(arm_joints[0], instance).index())
            .parent_body()
            .name()
        )
        floating = [b for b in plant.GetFloatingBaseBodies()]
        base = plant.get_body(floating[0]).name() if floating else "base"
        context = plant.CreateDefaultContext()
        q_rel, v_rel = _instance_index_maps(plant, joints)
        q_nominal = _nominal_pose(plant, instance, context, q_rel)
        return cls(
            urdf=Path(urdf),
            base_body=base,
            legs=legs,
            foot_frames=foot_frames,
            foot_radius=_foot_sphere(Path(urdf), foot_frames[legs[0]])[0],
            foot_sphere_center=_foot_sphere(Path(urdf), foot_frames[legs[0]])[1],
            leg_joints=leg_joints,
            arm_joints=arm_joints,
            gripper_frame=gripper,
            shoulder_frame=shoulder,
            joint_names=names,
            q_start={j.name(): q_rel[j.position_start()] for j in movable},
            v_start={j.name(): v_rel[j.velocity_start()] for j in movable},
            actuator_index={n: int(actuated[n].input_start()) for n in names},
            q_lower=np.array([j.position_lower_limits()[0] for j in movable]),
            q_upper=np.array([j.position_upper_limits()[0] for j in movable]),
            v_limit=np.array([j.velocity_upper_limits()[0] for j in movable]),
            effort_limit=np.array([actuated[n].effort_limit() for n in names]),
            total_mass=float(plant.CalcTotalMass(context, [instance])),
            q_nominal=q_nominal,
            nq=plant.num_positions(instance),
            nv=plant.num_velocities(instance),
        )


def add_robot(plant, name: str = "anymal_kinova"):
    """Parses the converted robot into `plant` (before Finalize); returns (instance, urdf)."""
    from pydrake.multibody.parsing import Parser

    urdf = ensure_model()
    parser = Parser(plant, name)
    (instance,) = parser.AddModels(str(urdf))
    return instance, urdf


@lru_cache(maxsize=4)
def load_robot_model(time_step: float = 0.0):
    """A stand-alone plant of the robot alone, finalized; returns (plant, instance, RobotModel).

    This is also the controllers' model of the robot: it knows nothing of the scene. The
    finalized plant is immutable and shared (each user makes its own Context).
    """
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(time_step)
    instance, urdf = add_robot(plant)
    plant.Finalize()
    return plant, instance, RobotModel.from_plant(plant, instance, urdf)


_LEG_ORDER = ("LF", "RF", "LH", "RH")


def _leg_order(leg: str) -> int:
    return _LEG_ORDER.index(leg) if leg in _LEG_ORDER else len(_LEG_ORDER)


def _srdf_chains(srdf: Path) -> dict[str, tuple[str, str]]:
    """SRDF group name -> (chain base link, chain tip link)."""
    out = {}
    for group in ET.parse(srdf).getroot().iter("group"):
        chain = group.find("chain")
        if chain is not None:
            out[group.get("name")] = (chain.get("base_link"), chain.get("tip_link"))
    return out


def _foot_sphere(urdf: Path, link_name: str) -> tuple[float, tuple[float, float, float]]:
    """(radius, centre in the link frame) of the link's collision sphere."""
    for link in ET.parse(urdf).getroot().findall("link"):
        if link.get("name") == link_name:
            collision = link.find("collision")
            sphere = collision.find("geometry/sphere") if collision is not None else None
            if sphere is not None:
                origin = collision.find("origin")
                xyz = origin.get("xyz", "0 0 0") if origin is not None else "0 0 0"
                return float(sphere.get("radius")), tuple(float(x) for x in xyz.split())
    raise ValueError(f"{urdf}: link {link_name} has no collision sphere")


def _instance_index_maps(plant, joints) -> tuple[dict[int, int], dict[int, int]]:
    """Plant-wide q and v indices -> indices within the model instance's own vectors."""
    q_idx, v_idx = [], []
    for j in joints:
        q_idx += range(j.position_start(), j.position_start() + j.num_positions())
        v_idx += range(j.velocity_start(), j.velocity_start() + j.num_velocities())
    return (
        {g: i for i, g in enumerate(sorted(q_idx))},
        {g: i for i, g in enumerate(sorted(v_idx))},
    )


def _nominal_pose(plant, instance, context, q_rel: dict[int, int]) -> np.ndarray:
    """The SRDF's `standing_with_arm_up` state as the instance's Drake q vector."""
    state = read_group_state(locate().srdf)
    q = plant.GetPositions(context, instance).copy()
    x, y, z, w = state.base_quat_xyzw
    q[0:4] = np.array([w, x, y, z]) / np.linalg.norm([w, x, y, z])
    q[4:7] = state.base_xyz
    for name, value in state.joints.items():
        joint = plant.GetJointByName(name, instance)
        q[q_rel[joint.position_start()]] = value
    return q
