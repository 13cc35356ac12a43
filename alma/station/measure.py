"""Ground-truth measurements from the simulator, for evaluation only (never fed back)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from pydrake.systems.framework import LeafSystem


class GraspWrenchMeter(LeafSystem):
    """The wrench a world-welded, grasped object exerts on the gripper, from the plant's joint
    reaction forces: λ_G = [moment; force] in W at the object's frame origin.

    The object's weld joint carries F_R (on the object, from the world); the object's balance
    F_R + F_gripper→object + m g = 0 gives λ_G = −F_gripper→object = F_R + m g (its COM is
    taken at its frame origin, where the grasp point is).
    """

    def __init__(self, plant, joint, mass: float):
        super().__init__()
        self.set_name(f"grasp_wrench_meter_{joint.name()}")
        self._index = int(joint.index())
        self._m_g = mass * plant.gravity_field().gravity_vector()
        self._plant, self._joint = plant, joint
        self._reaction = self.DeclareAbstractInputPort(
            "reaction_forces", plant.get_reaction_forces_output_port().Allocate()
        )
        self._body_poses = self.DeclareAbstractInputPort(
            "body_poses", plant.get_body_poses_output_port().Allocate()
        )
        self.DeclareVectorOutputPort("wrench", 6, self._calc)

    def _calc(self, context, out):
        F = self._reaction.Eval(context)[self._index]
        X_WC = self._body_poses.Eval(context)[int(self._joint.child_body().index())]
        X_WJ = X_WC @ self._joint.frame_on_child().GetFixedPoseInBodyFrame()
        R = X_WJ.rotation().matrix()
        out.SetFromVector(np.concatenate([R @ F.rotational(), R @ F.translational() + self._m_g]))


@dataclass(frozen=True)
class CopSample:
    """The layout of `CenterOfPressureMeter`'s `cop` port: the centre of pressure p_CoP =
    Σ f_z,i p_i / Σ f_z,i of the feet's contacts (W), the total normal force Σ f_z,i (N) and
    each foot's normal force (N, `RobotModel.legs` order). No contact: zeros."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    normal_force: float = 0.0
    foot_forces: tuple = (0.0, 0.0, 0.0, 0.0)
    SIZE: ClassVar[int] = 8

    def to_vector(self) -> np.ndarray:
        return np.array([self.x, self.y, self.z, self.normal_force, *self.foot_forces], float)

    @classmethod
    def from_vector(cls, v) -> CopSample:
        v = np.asarray(v, float)
        return cls(
            float(v[0]), float(v[1]), float(v[2]), float(v[3]), tuple(float(f) for f in v[4:8])
        )


class CenterOfPressureMeter(LeafSystem):
    """The physical ZMP: the centre of pressure of the robot's feet from the simulator's contact
    results (`sim_contact_results`; evaluation only). A foot's contact force f_i at p_i is the
    force on the foot (the ground's push, f_z > 0); on flat ground the CoP is the ZMP.
    `foot_bodies`: the 4 feet in `CopSample.foot_forces` order."""

    def __init__(self, plant, foot_bodies):
        super().__init__()
        self.set_name("center_of_pressure_meter")
        if len(foot_bodies) != 4:
            raise ValueError(f"CopSample holds 4 feet, got {len(foot_bodies)}")
        self._feet = {int(b.index()): i for i, b in enumerate(foot_bodies)}
        self._results = self.DeclareAbstractInputPort(
            "contact_results", plant.get_contact_results_output_port().Allocate()
        )
        self.DeclareVectorOutputPort("cop", CopSample.SIZE, self._calc)

    def _calc(self, context, out):
        results = self._results.Eval(context)
        feet, moment = np.zeros(4), np.zeros(3)
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            a, b = int(info.bodyA_index()), int(info.bodyB_index())
            foot = self._feet.get(b, self._feet.get(a))
            if foot is None:
                continue
            f = info.contact_force()[2] * (
                1.0 if b in self._feet else -1.0
            )  # (the force on body B, in W)
            feet[foot] += f
            moment += f * info.contact_point()
        fz = float(feet.sum())
        p = moment / fz if fz > 1e-9 else np.zeros(3)
        out.SetFromVector(CopSample(*p, fz, tuple(feet)).to_vector())
