"""Ground-truth measurements from the simulator, for evaluation only (never fed back)."""

from __future__ import annotations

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
        self._reaction = self.DeclareAbstractInputPort("reaction_forces", plant.get_reaction_forces_output_port().Allocate())
        self._body_poses = self.DeclareAbstractInputPort("body_poses", plant.get_body_poses_output_port().Allocate())
        self.DeclareVectorOutputPort("wrench", 6, self._calc)

    def _calc(self, context, out):
        F = self._reaction.Eval(context)[self._index]
        X_WC = self._body_poses.Eval(context)[int(self._joint.child_body().index())]
        X_WJ = X_WC @ self._joint.frame_on_child().GetFixedPoseInBodyFrame()
        R = X_WJ.rotation().matrix()
        out.SetFromVector(np.concatenate([R @ F.rotational(), R @ F.translational() + self._m_g]))
