"""`JointPdController`: joint PD about a posture + gravity compensation, at its real rate.

The stand controller of the foundation. A periodic discrete update at `rate_hz` computes
τ = Kp (q_j* − q_j) − Kd q̇_j + τ_g (see `gravity.py`) on the controller's own model of the
robot (which knows nothing of the scene), clamped to the effort limits; torques are held
between updates. Non-finite state → zero torque for that tick, counted in the `faults` output.

Outputs: `actuation` (τ, clamped), `torque_demand` (τ as computed, before the clamp: the torque
limits are judged on it), both in `RobotModel.joint_names` order, and `faults`.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import LeafSystem

from alma.control.gravity import contact_gravity_compensation, joint_pd
from alma.robot.model import RobotModel, load_robot_model
from alma.scenario import JointPd


class JointPdController(LeafSystem):
    def __init__(
        self,
        config: JointPd,
        q_des: np.ndarray | None = None,
        effort_limit: np.ndarray | None = None,
    ):
        """`effort_limit`: the drives' limits τ_max (default: the model's)."""
        super().__init__()
        self.set_name("joint_pd_controller")
        self._plant, self._instance, self._model = load_robot_model()
        m: RobotModel = self._model
        self._context = self._plant.CreateDefaultContext()
        self._config = config
        self._q_des = (
            m.nominal_joint_positions.copy() if q_des is None else np.asarray(q_des, float)
        )
        is_leg = np.array([any(j in js for js in m.leg_joints.values()) for j in m.joint_names])
        self._qj = m.joint_q_indices
        self._vj = m.joint_v_indices
        self._plant.SetPositions(self._context, m.q_nominal)
        M_jj = np.diag(self._plant.CalcMassMatrix(self._context))[self._vj]
        w = 2 * np.pi * config.arm_frequency_hz
        self._kp = np.where(is_leg, config.kp_leg, M_jj * w**2)
        self._kd = np.where(is_leg, config.kd_leg, 2 * config.arm_damping_ratio * w * M_jj)
        self._feet = [self._plant.GetFrameByName(f) for f in m.foot_frames.values()]
        self._p_foot = np.array(m.foot_sphere_center)
        self._limit = m.effort_limit if effort_limit is None else np.asarray(effort_limit, float)

        self._state_port = self.DeclareVectorInputPort("estimated_state", m.nq + m.nv)
        n = m.n_joints
        self._tau_index = self.DeclareDiscreteState(n)
        self._demand_index = self.DeclareDiscreteState(n)
        self._fault_index = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / config.rate_hz, 0.0, self._update)
        self.DeclareStateOutputPort("actuation", self._tau_index)
        self.DeclareStateOutputPort("torque_demand", self._demand_index)
        self.DeclareStateOutputPort("faults", self._fault_index)

    @property
    def model(self) -> RobotModel:
        return self._model

    def _update(self, context, discrete_state):
        x = self._state_port.Eval(context)
        if not np.all(np.isfinite(x)):
            discrete_state.get_mutable_vector(self._tau_index).SetZero()
            discrete_state.get_mutable_vector(self._demand_index).SetZero()
            faults = discrete_state.get_mutable_vector(self._fault_index)
            faults.SetAtIndex(0, faults.GetAtIndex(0) + 1)
            return
        demand = self.torque_demand(x)
        discrete_state.get_mutable_vector(self._demand_index).SetFromVector(demand)
        discrete_state.get_mutable_vector(self._tau_index).SetFromVector(
            np.clip(demand, -self._limit, self._limit)
        )

    def torque_demand(self, x: np.ndarray) -> np.ndarray:
        """τ = Kp (q_j* − q_j) − Kd q̇_j + τ_g at the state x, before the clamp."""
        m = self._model
        q, v = x[: m.nq], x[m.nq :]
        tau = joint_pd(q[self._qj], v[self._vj], self._q_des, self._kp, self._kd)
        if self._config.gravity_compensation:
            plant, ctx = self._plant, self._context
            plant.SetPositions(ctx, q)
            plant.SetVelocities(ctx, np.zeros(m.nv))
            g = -plant.CalcGravityGeneralizedForces(ctx)
            world = plant.world_frame()
            J_c = np.vstack(
                [
                    plant.CalcJacobianTranslationalVelocity(
                        ctx, JacobianWrtVariable.kV, f, self._p_foot, world, world
                    )
                    for f in self._feet
                ]
            )
            tau_g, _ = contact_gravity_compensation(g, J_c)
            tau = tau + tau_g[self._vj - 6]
        return tau
