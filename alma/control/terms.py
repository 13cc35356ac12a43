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
    X_WG: object  # RigidTransform of the gripper frame G
    V_WG: np.ndarray  # (6,) [ω; v] of G
    J_G: np.ndarray  # (6, nv) rows [ω; v]
    Jdu_G: np.ndarray  # (6,)
    p_WS: np.ndarray  # (3,) shoulder (arm mount) origin
    mass: float
    legs: tuple  # leg names, in the order of the stacked foot arrays below
    J_feet_all: np.ndarray  # (3·n_legs, nv): foot contact-point Jacobians stacked in `legs` order
    Jdu_feet_all: np.ndarray  # (3·n_legs,) J̇u of the same points
    p_feet_all: np.ndarray  # (n_legs, 3) contact points (foot sphere centres)
    v_feet_all: np.ndarray  # (3·n_legs,) their velocities J u

    # Per-leg views of the stacked arrays (leg -> array), for readers that think in legs.
    @property
    def p_feet(self) -> dict:
        return dict(zip(self.legs, self.p_feet_all))

    @property
    def v_feet(self) -> dict:
        return {leg: self.v_feet_all[3 * i : 3 * i + 3] for i, leg in enumerate(self.legs)}

    @property
    def J_feet(self) -> dict:
        return {leg: self.J_feet_all[3 * i : 3 * i + 3] for i, leg in enumerate(self.legs)}

    @property
    def Jdu_feet(self) -> dict:
        return {leg: self.Jdu_feet_all[3 * i : 3 * i + 3] for i, leg in enumerate(self.legs)}


class DynamicsTerms:
    """Computes `Terms` on a private context of the controller's model plant."""

    def __init__(self, plant, model: RobotModel, mass_scales: dict | None = None):
        """`mass_scales`: body name -> factor on that body's mass in this model only (a
        controller whose model is wrong: the robustness campaign's ±10 % mass errors). The
        COM terms then use the model's own total mass."""
        self.plant = plant
        self.model = model
        self.context = plant.CreateDefaultContext()
        for name, scale in (mass_scales or {}).items():
            if not (np.isfinite(scale) and scale > 0):
                raise ValueError(
                    f"mass scale of body {name!r} must be finite and > 0, got {scale!r}"
                )
            body = plant.GetBodyByName(name)
            body.SetMass(self.context, body.get_mass(self.context) * float(scale))
        self._world = plant.world_frame()
        self._feet = {leg: plant.GetFrameByName(model.foot_frames[leg]) for leg in model.legs}
        self._p_foot = np.array(model.foot_sphere_center, float)
        self._gripper = plant.GetFrameByName(model.gripper_frame)
        self._shoulder = plant.GetFrameByName(model.shoulder_frame)
        self._base = plant.GetBodyByName(model.base_body)
        self._zero3 = np.zeros(3)
        self.mass = (
            float(plant.CalcTotalMass(self.context)) if mass_scales else float(model.total_mass)
        )
        self._gravity = plant.gravity_field().gravity_vector()
        self._kV = JacobianWrtVariable.kV
        self._legs = tuple(model.legs)
        self._x = np.zeros(plant.num_positions() + plant.num_velocities())

    def update(self, q: np.ndarray, u: np.ndarray) -> Terms:
        """All terms at (q, u): ~20 Drake queries, every array freshly allocated (a caller may
        keep the Terms of several updates, e.g. for finite differences)."""
        plant, ctx, W, kV, p_F = self.plant, self.context, self._world, self._kV, self._p_foot
        x = self._x
        x[: q.shape[0]] = q
        x[q.shape[0] :] = u
        plant.SetPositionsAndVelocities(ctx, x)
        M = plant.CalcMassMatrix(ctx)
        Cu = plant.CalcBiasTerm(ctx)
        m = self.mass
        M_lin = M[3:6]
        J_com = M_lin / m
        # Gravity acts through the COM only: τ_g = J_comᵀ m g = M[3:6]ᵀ g.
        g = self._gravity @ M_lin
        g *= -1.0
        h = Cu + g
        n_f = len(self._feet)
        J_all = np.empty((3 * n_f, M.shape[0]))
        Jdu_all = np.empty(3 * n_f)
        P_all = np.empty((n_f, 3))
        for i, frame in enumerate(self._feet.values()):
            J_all[3 * i : 3 * i + 3] = plant.CalcJacobianTranslationalVelocity(
                ctx, kV, frame, p_F, W, W
            )
            Jdu_all[3 * i : 3 * i + 3] = plant.CalcBiasTranslationalAcceleration(
                ctx, kV, frame, p_F, W, W
            )[:, 0]
            P_all[i] = plant.CalcPointsPositions(ctx, frame, p_F, W)[:, 0]
        J_G = plant.CalcJacobianSpatialVelocity(ctx, kV, self._gripper, self._zero3, W, W)
        A_bias = plant.CalcBiasSpatialAcceleration(ctx, kV, self._gripper, self._zero3, W, W)
        X_WB = self._base.EvalPoseInWorld(ctx)
        X_WG = self._gripper.CalcPoseInWorld(ctx)
        R_WB = X_WB.rotation()
        return Terms(
            q=q,
            u=u,
            M=M,
            h=h,
            g=g,
            R_WB=R_WB.matrix(),
            quat_WB=R_WB.ToQuaternion(),
            quat_WG=X_WG.rotation().ToQuaternion(),
            p_WB=X_WB.translation(),
            p_com=plant.CalcCenterOfMassPositionInWorld(ctx),
            v_com=J_com @ u,
            J_com=J_com,
            Jdu_com=Cu[3:6] / m,
            X_WG=X_WG,
            V_WG=J_G @ u,
            J_G=J_G,
            Jdu_G=np.concatenate([A_bias.rotational(), A_bias.translational()]),
            p_WS=plant.CalcPointsPositions(ctx, self._shoulder, self._zero3, W)[:, 0],
            mass=m,
            legs=self._legs,
            J_feet_all=J_all,
            Jdu_feet_all=Jdu_all,
            p_feet_all=P_all,
            v_feet_all=J_all @ u,
        )
