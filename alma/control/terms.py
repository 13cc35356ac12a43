"""Per-tick dynamics terms of the controller's robot model (M, h, Jacobians, J̇u).

Everything the tasks of Table I need, computed once per tick from (q, u) on the controller's
own MultibodyPlant (the robot alone; it knows nothing of the scene). Vectors follow Drake's
floating-base layout u = [ω_WB; v_WB; q̇_j] (base twist in the world frame W), and

    M(q) u̇ + h(q, u) = Sᵀτ + J_sᵀλ,   h = C(q, u)u − τ_g(q).

The COM terms come for free from M and h: with the base's linear velocity a generalized
velocity (world frame), the base-translation rows of M are the total linear momentum map,
M[3:6, :] = m J_com, and the same rows of the Coriolis term are its time derivative,
(C u)[3:6] = m J̇_com u. This avoids `CalcBiasCenterOfMassTranslationalAcceleration`
(~100 µs from Python), and gravity acts through the COM alone, τ_g = J_comᵀ m g. The tests
(`tests/control/test_terms.py`) check these against finite differences and inverse dynamics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable

from alma.robot.model import RobotModel


@dataclass
class Terms:
    """The terms of one tick (all in the world frame W unless named otherwise)."""

    q: np.ndarray
    u: np.ndarray
    M: np.ndarray  # (nv, nv)
    h: np.ndarray  # (nv,) C u − τ_g
    g: np.ndarray  # (nv,) −τ_g, the gravity part of h
    R_WB: np.ndarray  # (3, 3) base orientation
    quat_WB: object  # the same as a Drake Quaternion
    quat_WG: object  # gripper orientation as a Drake Quaternion
    p_WB: np.ndarray  # (3,) base origin
    p_com: np.ndarray  # (3,) whole-body COM
    v_com: np.ndarray
    J_com: np.ndarray  # (3, nv)
    Jdu_com: np.ndarray  # (3,) J̇_com u
    p_feet: dict  # leg -> (3,) contact point (foot sphere centre)
    v_feet: dict
    J_feet: dict  # leg -> (3, nv)
    Jdu_feet: dict  # leg -> (3,)
    X_WG: object  # RigidTransform of the gripper frame G
    V_WG: np.ndarray  # (6,) [ω; v] of G
    J_G: np.ndarray  # (6, nv) rows [ω; v]
    Jdu_G: np.ndarray  # (6,)
    p_WS: np.ndarray  # (3,) shoulder (arm mount) origin
    mass: float


class DynamicsTerms:
    """Computes `Terms` on a private context of the controller's model plant."""

    def __init__(self, plant, model: RobotModel):
        self.plant = plant
        self.model = model
        self.context = plant.CreateDefaultContext()
        self._world = plant.world_frame()
        self._feet = {leg: plant.GetFrameByName(f) for leg, f in model.foot_frames.items()}
        self._p_foot = np.array(model.foot_sphere_center, float)
        self._gripper = plant.GetFrameByName(model.gripper_frame)
        self._shoulder = plant.GetFrameByName(model.shoulder_frame)
        self._base = plant.GetBodyByName(model.base_body)
        self._zero3 = np.zeros(3)
        self.mass = float(model.total_mass)
        self._gravity = plant.gravity_field().gravity_vector()

    def update(self, q: np.ndarray, u: np.ndarray) -> Terms:
        plant, ctx, W = self.plant, self.context, self._world
        plant.SetPositionsAndVelocities(ctx, np.concatenate([q, u]))
        M = plant.CalcMassMatrix(ctx)
        Cu = plant.CalcBiasTerm(ctx)
        m = self.mass
        J_com = M[3:6] / m
        # Gravity acts through the COM only: τ_g = J_comᵀ m g = M[3:6]ᵀ g.
        g = -M[3:6].T @ self._gravity
        h = Cu + g
        kV = JacobianWrtVariable.kV
        J_feet, Jdu_feet, p_feet, v_feet = {}, {}, {}, {}
        for leg, frame in self._feet.items():
            J = plant.CalcJacobianTranslationalVelocity(ctx, kV, frame, self._p_foot, W, W)
            J_feet[leg] = J
            Jdu_feet[leg] = plant.CalcBiasTranslationalAcceleration(ctx, kV, frame, self._p_foot, W, W)[:, 0]
            p_feet[leg] = frame.CalcPoseInWorld(ctx).multiply(self._p_foot)
            v_feet[leg] = J @ u
        J_G = plant.CalcJacobianSpatialVelocity(ctx, kV, self._gripper, self._zero3, W, W)
        A_bias = plant.CalcBiasSpatialAcceleration(ctx, kV, self._gripper, self._zero3, W, W)
        X_WB = self._base.EvalPoseInWorld(ctx)
        X_WG = self._gripper.CalcPoseInWorld(ctx)
        return Terms(
            q=q,
            u=u,
            M=M,
            h=h,
            g=g,
            R_WB=X_WB.rotation().matrix(),
            quat_WB=X_WB.rotation().ToQuaternion(),
            quat_WG=X_WG.rotation().ToQuaternion(),
            p_WB=X_WB.translation(),
            p_com=plant.CalcCenterOfMassPositionInWorld(ctx),
            v_com=J_com @ u,
            J_com=J_com,
            Jdu_com=Cu[3:6] / m,
            p_feet=p_feet,
            v_feet=v_feet,
            J_feet=J_feet,
            Jdu_feet=Jdu_feet,
            X_WG=X_WG,
            V_WG=J_G @ u,
            J_G=J_G,
            Jdu_G=np.concatenate([A_bias.rotational(), A_bias.translational()]),
            p_WS=self._shoulder.CalcPoseInWorld(ctx).translation(),
            mass=m,
        )
