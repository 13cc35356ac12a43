"""The closing gripper's pull onto a handle (sim only): a spring-damper G ↔ grasp frame H,
switched and ramped by the `GraspMonitor` before the weld takes over (`alma/manipulation/grasp.py`).

For capture k with scale s_k ∈ [0, 1] (a numeric parameter; 0: slack), on the gripper body at G:

    f = s_k (K_f (p_H − p_G) + D_f (v_H − v_G)),   τ = s_k (K_t log(R_H R_Gᵀ) + D_t (ω_H − ω_G))

(world frame; log via Drake's AngleAxis, so any relative orientation is fine: no roll-pitch-yaw
gimbal lock), and the opposite wrench on the object body at H. The forces are applied through the
plant's `applied_spatial_force` input, appended to what arrives on this system's own
`applied_spatial_force` input (the scenario's pushes, the human), which the station exports.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce, SpatialVelocity
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import BasicVector, LeafSystem

from alma.manipulation.pose_integration import rotation_log


class GraspCapture(LeafSystem):
    """Inputs `applied_spatial_force` (optional), `body_poses`, `body_spatial_velocities` (the
    plant's); output `spatial_forces` (to the plant). One capture per (G, H) frame pair."""

    def __init__(self, pairs, gains):
        super().__init__()
        self.set_name("grasp_capture")
        self._gains = gains  # grasp.Capture
        self._pairs = [
            (
                G.body().index(),
                G.GetFixedPoseInBodyFrame(),
                H.body().index(),
                H.GetFixedPoseInBodyFrame(),
            )
            for G, H in pairs
        ]
        self._scale = self.DeclareNumericParameter(BasicVector(np.zeros(len(pairs))))
        empty = AbstractValue.Make([ExternallyAppliedSpatialForce()])
        self._external = self.DeclareAbstractInputPort("applied_spatial_force", empty)
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()])
        )
        self._velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities", AbstractValue.Make([SpatialVelocity()])
        )
        self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc,
        )

    def set_scale(self, context, k: int, scale: float) -> None:
        """Capture k's scale in this system's (mutable) context."""
        context.get_mutable_numeric_parameter(self._scale).SetAtIndex(k, float(scale))

    def _calc(self, context, out) -> None:
        forces = list(self._external.Eval(context)) if self._external.HasValue(context) else []
        scales = context.get_numeric_parameter(self._scale).get_value()
        if np.any(scales > 0):
            poses, vels = self._poses.Eval(context), self._velocities.Eval(context)
            c = self._gains
            for s, (bg, X_BG, bh, X_OH) in zip(scales, self._pairs):
                if s <= 0:
                    continue
                X_WB, X_WO = poses[int(bg)], poses[int(bh)]
                X_WG, X_WH = X_WB @ X_BG, X_WO @ X_OH
                V_B = vels[int(bg)].Shift(X_WB.rotation().multiply(X_BG.translation()))
                V_O = vels[int(bh)].Shift(X_WO.rotation().multiply(X_OH.translation()))
                e_R = rotation_log(X_WH.rotation().matrix() @ X_WG.rotation().matrix().T)
                f = s * (
                    c.force_stiffness * (X_WH.translation() - X_WG.translation())
                    + c.force_damping * (V_O.translational() - V_B.translational())
                )
                tau = s * (
                    c.torque_stiffness * e_R
                    + c.torque_damping * (V_O.rotational() - V_B.rotational())
                )
                forces.append(_applied(bg, X_BG.translation(), tau, f))
                forces.append(_applied(bh, X_OH.translation(), -tau, -f))
        out.set_value(forces)


def _applied(body_index, p_BoBq_B, tau, f) -> ExternallyAppliedSpatialForce:
    F = ExternallyAppliedSpatialForce()
    F.body_index, F.p_BoBq_B, F.F_Bq_W = body_index, p_BoBq_B, SpatialForce(tau, f)
    return F
