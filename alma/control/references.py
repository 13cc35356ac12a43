"""The whole-body controller's references and contact state, and their port vectors.

Port layouts (all world frame W; quaternions w, x, y, z; twists and wrenches [angular; linear]):

    contact_state       5   LF, RF, LH, RH, gripper  (1 = in contact)
    com_ref             9   p, ṗ, p̈ of the whole-body COM
    torso_ref          13   z, ż, z̈ of the base; q_WB (4); ω_WB (3); ω̇_WB (3)
    swing_feet_ref     36   per leg (LF, RF, LH, RH): p, ṗ, p̈ of the foot contact point
    gripper_ref        19   p_WG (3), q_WG (4), twist [ω; v] (6), acceleration [ω̇; v̇] (6)
    gripper_wrench_ref  6   w_ref = [moment; force] of λ_G: the environment's wrench on the
                            gripper at G (the paper's S_G λ = w_ref); pushing = −force
    gripper_mode        1   0 = motion tracking (eq. 2), 1 = contact wrench
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RotationMatrix

PORT_SIZES = {
    "contact_state": 5,
    "com_ref": 9,
    "torso_ref": 13,
    "swing_feet_ref": 36,
    "gripper_ref": 19,
    "gripper_wrench_ref": 6,
    "gripper_mode": 1,
}
GRIPPER_MOTION, GRIPPER_WRENCH = 0, 1


@dataclass
class Trajectory3:
    """A point reference: position, velocity, acceleration."""

    p: np.ndarray = field(default_factory=lambda: np.zeros(3))
    v: np.ndarray = field(default_factory=lambda: np.zeros(3))
    a: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @classmethod
    def from_vector(cls, x) -> Trajectory3:
        x = np.asarray(x, float)
        return cls(x[0:3].copy(), x[3:6].copy(), x[6:9].copy())

    def vector(self) -> np.ndarray:
        return np.concatenate([self.p, self.v, self.a])


@dataclass
class Orientation:
    """An orientation reference: unit quaternion (w, x, y, z), angular velocity and acceleration."""

    quat: np.ndarray = field(default_factory=lambda: np.array([1.0, 0, 0, 0]))
    w: np.ndarray = field(default_factory=lambda: np.zeros(3))
    dw: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass
class WbcReferences:
    contact: np.ndarray  # (5,) bool: LF, RF, LH, RH, gripper
    com: Trajectory3
    height: np.ndarray  # (3,) z, ż, z̈
    torso: Orientation
    feet: list  # 4 x Trajectory3
    gripper_p: Trajectory3
    gripper_R: Orientation
    gripper_wrench: np.ndarray  # (6,)
    gripper_mode: int

    @classmethod
    def from_ports(cls, contact, com, torso, feet, gripper, wrench, mode) -> WbcReferences:
        """References over port vectors. The fields are views of the given vectors (no
        copies: a port's Eval is a fresh array already); replace a field rather than write
        into it."""
        torso, gripper, com, feet = (np.asarray(x, float) for x in (torso, gripper, com, feet))
        return cls(
            contact=np.asarray(contact) > 0.5,
            com=Trajectory3(com[0:3], com[3:6], com[6:9]),
            height=torso[0:3],
            torso=Orientation(torso[3:7], torso[7:10], torso[10:13]),
            feet=[
                Trajectory3(
                    feet[9 * i : 9 * i + 3],
                    feet[9 * i + 3 : 9 * i + 6],
                    feet[9 * i + 6 : 9 * i + 9],
                )
                for i in range(4)
            ],
            gripper_p=Trajectory3(gripper[0:3], gripper[10:13], gripper[16:19]),
            gripper_R=Orientation(gripper[3:7], gripper[7:10], gripper[13:16]),
            gripper_wrench=np.asarray(wrench, float),
            gripper_mode=int(round(float(np.asarray(mode).reshape(-1)[0]))),
        )

    def port_vectors(self) -> dict[str, np.ndarray]:
        return {
            "contact_state": self.contact.astype(float),
            "com_ref": self.com.vector(),
            "torso_ref": np.concatenate(
                [self.height, self.torso.quat, self.torso.w, self.torso.dw]
            ),
            "swing_feet_ref": np.concatenate([f.vector() for f in self.feet]),
            "gripper_ref": np.concatenate(
                [
                    self.gripper_p.p,
                    self.gripper_R.quat,
                    self.gripper_R.w,
                    self.gripper_p.v,
                    self.gripper_R.dw,
                    self.gripper_p.a,
                ]
            ),
            "gripper_wrench_ref": self.gripper_wrench,
            "gripper_mode": np.array([float(self.gripper_mode)]),
        }


PACKED_SIZE = 1 + sum(PORT_SIZES.values())


def from_port_vectors(v: dict) -> WbcReferences:
    return WbcReferences.from_ports(
        v["contact_state"],
        v["com_ref"],
        v["torso_ref"],
        v["swing_feet_ref"],
        v["gripper_ref"],
        v["gripper_wrench_ref"],
        v["gripper_mode"],
    )


def pack(refs: WbcReferences) -> np.ndarray:
    """[valid = 1; port vectors in PORT_SIZES order]: references as one discrete-state vector."""
    vectors = refs.port_vectors()
    return np.concatenate([[1.0]] + [vectors[name] for name in PORT_SIZES])


def unpack(v: np.ndarray) -> WbcReferences | None:
    """The inverse of `pack`; None for a vector not yet written (valid = 0)."""
    if v[0] < 0.5:
        return None
    v = np.array(v, float)  # one copy: the references are views of it (v may be a context's memory)
    vectors, i = {}, 1
    for name, size in PORT_SIZES.items():
        vectors[name], i = v[i : i + size], i + size
    return from_port_vectors(vectors)


def hold_references(terms, legs) -> WbcReferences:
    """References that hold the measured configuration still (used for unconnected inputs)."""

    q_WB = RotationMatrix(terms.R_WB).ToQuaternion()
    q_WG = terms.X_WG.rotation().ToQuaternion()
    return WbcReferences(
        contact=np.array([True] * len(legs) + [False]),
        com=Trajectory3(terms.p_com.copy()),
        height=np.array([terms.p_WB[2], 0.0, 0.0]),
        torso=Orientation(np.array([q_WB.w(), q_WB.x(), q_WB.y(), q_WB.z()])),
        feet=[Trajectory3(terms.p_feet[leg].copy()) for leg in legs],
        gripper_p=Trajectory3(terms.X_WG.translation().copy()),
        gripper_R=Orientation(np.array([q_WG.w(), q_WG.x(), q_WG.y(), q_WG.z()])),
        gripper_wrench=np.zeros(6),
        gripper_mode=GRIPPER_MOTION,
    )
