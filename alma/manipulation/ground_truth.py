"""Ground truth of the feet's contact forces from the simulator (evaluation only, never fed back):
the reference the estimates of `contact_estimation.py` are judged against."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from alma.robot.model import RobotModel


class FootContactForceMeter(LeafSystem):
    """Sum of the point-contact forces on each foot's body, in W, from the station's
    `sim_contact_results`: output `foot_forces` (3 per leg, LF, RF, LH, RH — the layout of the
    first 12 entries of λ). Point contact only (the scenarios' `contact_model: point`)."""

    def __init__(self, plant, model: RobotModel, robot_instance):
        super().__init__()
        self.set_name("foot_contact_force_meter")
        self._legs = model.legs
        self._foot_body = {
            leg: int(plant.GetBodyByName(model.foot_frames[leg], robot_instance).index())
            for leg in model.legs
        }
        self._results = self.DeclareAbstractInputPort(
            "contact_results", plant.get_contact_results_output_port().Allocate()
        )
        self.DeclareVectorOutputPort("foot_forces", 3 * len(model.legs), self._calc)

    def _calc(self, context, out):
        results = self._results.Eval(context)
        if results.num_hydroelastic_contacts() > 0:
            raise ValueError(
                "FootContactForceMeter reads point contacts only; the plant reports hydroelastic ones"
            )
        f = {leg: np.zeros(3) for leg in self._legs}
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            a, b = int(info.bodyA_index()), int(info.bodyB_index())
            for leg, body in self._foot_body.items():
                if body == b:
                    f[leg] += info.contact_force()  # on B, in W
                elif body == a:
                    f[leg] -= info.contact_force()
        out.SetFromVector(np.concatenate([f[leg] for leg in self._legs]))


class BodyPoseMeter(LeafSystem):
    """Poses of some bodies from the station's `sim_body_poses` (evaluation only): output `poses`
    (7 per body: p_WB (3), q_WB wxyz (4)), for logs of scene objects (a box, a door leaf)."""

    def __init__(self, plant, bodies):
        super().__init__()
        self.set_name("body_pose_meter")
        self._bodies = [int(b.index()) for b in bodies]
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", plant.get_body_poses_output_port().Allocate()
        )
        self.DeclareVectorOutputPort("poses", 7 * len(self._bodies), self._calc)

    def _calc(self, context, out):
        poses = self._poses.Eval(context)
        v = []
        for b in self._bodies:
            X = poses[b]
            q = X.rotation().ToQuaternion()
            v += list(X.translation()) + [q.w(), q.x(), q.y(), q.z()]
        out.SetFromVector(np.array(v))
