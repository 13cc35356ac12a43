"""The state estimator's leg kinematics in Drake (the reference for the compiled core's Pinocchio
kinematics, `NativeStateEstimator.leg_kinematics`): the caller's share of `EstimatorInputs` from
the encoders alone, on the robot-alone plant with the base at the origin (world = base frame B).
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable

from alma.robot.model import load_robot_model


class LegKinematics:
    """`(q_j) → (foot centres in B (4, 3), ∂/∂q_leg (4, 3, 3), foot angular-rate Jacobians
    (4, 3, 3))`."""

    def __init__(self):
        plant, _, model = load_robot_model()
        self.plant, self.model = plant, model
        self.context = plant.CreateDefaultContext()
        self.q = model.q_nominal.copy()
        self.q[0:7] = [1, 0, 0, 0, 0, 0, 0]  # base at the origin: world = base frame
        self.frames = [plant.GetFrameByName(model.foot_frames[leg]) for leg in model.legs]
        self.p_F = np.array(model.foot_sphere_center, float)
        self.v_cols = [
            np.array([model.v_start[j] for j in model.leg_joints[leg]]) for leg in model.legs
        ]
        self.leg_joints = leg_joint_indices(model)
        self.q_idx = model.joint_q_indices

    def __call__(self, q_j: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        plant, ctx, W, kV = (
            self.plant,
            self.context,
            self.plant.world_frame(),
            JacobianWrtVariable.kV,
        )
        q = self.q
        q[self.q_idx] = q_j
        plant.SetPositions(ctx, q)
        p, J, Jw = np.empty((4, 3)), np.empty((4, 3, 3)), np.empty((4, 3, 3))
        for i, frame in enumerate(self.frames):
            p[i] = plant.CalcPointsPositions(ctx, frame, self.p_F, W)[:, 0]
            J[i] = plant.CalcJacobianTranslationalVelocity(ctx, kV, frame, self.p_F, W, W)[
                :, self.v_cols[i]
            ]
            Jw[i] = plant.CalcJacobianAngularVelocity(ctx, kV, frame, W, W)[:, self.v_cols[i]]
        return p, J, Jw


def leg_joint_indices(model) -> np.ndarray:
    """(4, 3): each leg's joints (legs in `model.legs` order) as indices into the joint vectors."""
    names = list(model.joint_names)
    return np.array([[names.index(j) for j in model.leg_joints[leg]] for leg in model.legs])
