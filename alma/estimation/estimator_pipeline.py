"""One estimator tick from the robot's raw sensors: foot forces, leg kinematics, the filter.

`EstimatorPipeline.step(memory, t, imu, q_j, q̇_j, τ, schedule)` is pure (memory in → memory
out), the whole of what the `StateEstimator` system does per 400 Hz tick:

1. **Foot forces** (stance evidence): the generalized-momentum observer (De Luca's residual, as
   `alma.estimation.limb_observer`) on the rows of each leg's joints, evaluated at the last
   estimate's base state and this tick's encoders (M, h, J of the previous tick, as a diagram
   one tick late sees them):

       r_k = (1 − a) r_{k−1} + a [M_{k−1,j}(u_k − u_{k−1})/Δt + h_{k−1,j} − τ_j],  a = K_O Δt,
       f_i = J_i,jᵀ⁻¹ r_i   (foot i's force in W; its z the normal force)

2. **Leg kinematics** from the encoders (base frame B): Pinocchio in the compiled core
   (backend "native"), Drake's `LegKinematics` (backend "python").
3. **The filter** (`StateEstimator`, or `NativeStateEstimator` on the compiled core).

memory = [ filter memory (`estimator_layout.MEMORY`) | observer (`OBSERVER`) ]. A non-finite
encoder or torque sample leaves the observer as it was (its forces held); the filter rejects
the sample itself. The dynamics terms come from `alma._native.Model` (native) or
`DynamicsTerms` (python).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from alma.control.native_model import native_model
from alma.control.terms import DynamicsTerms
from alma.estimation.estimator_layout import (
    MEMORY,
    EstimatorConfig,
    EstimatorInputs,
    EstimatorOutput,
    Layout,
)
from alma.estimation.leg_kinematics import LegKinematics, leg_joint_indices
from alma.estimation.native_estimator import NativeStateEstimator
from alma.estimation.state_estimator import StateEstimator
from alma.robot.model import load_robot_model
from alma.station.sim.imu_sensors import base_to_imu

# 1/s, the momentum observer's bandwidth (the planner's early-touchdown observer's order)
OBSERVER_GAIN = 50.0
BACKENDS = ("native", "python")


def observer_layout(nv: int, n_rows: int) -> Layout:
    """The observer's memory: M's leg rows, h, u of the last tick, the residuals r, the legs'
    J_i,j blocks (row-major 3 × 3 each)."""
    return Layout(
        [
            ("running", 1),
            ("t", 1),
            ("M_rows", n_rows * nv),
            ("h", nv),
            ("u", nv),
            ("r", n_rows),
            ("J_legs", 3 * n_rows),
        ]
    )


class EstimatorPipeline:
    """The filter, its leg kinematics and its foot-force observer for `model` (a RobotModel)."""

    def __init__(
        self,
        model,
        config: EstimatorConfig | None = None,
        backend: str = "native",
        observer_gain: float = OBSERVER_GAIN,
    ):

        if backend not in BACKENDS:
            raise ValueError(f"estimator backend must be one of {BACKENDS}, got {backend!r}")
        self.model, self.backend, self.gain = model, backend, float(observer_gain)
        config = config or EstimatorConfig()
        if config.robot_weight == 0.0:
            config = replace(config, robot_weight=model.total_mass * 9.81)
        plant, instance, _ = load_robot_model()
        X_BS = base_to_imu(plant, instance, model.base_body)
        self.reference = StateEstimator(
            config,
            X_BS.rotation().matrix(),
            X_BS.translation(),
            model.foot_radius,
            leg_joint_indices(model),
            model.n_joints,
        )
        self.config = config
        legs = [[model.v_start[j] for j in model.leg_joints[leg]] for leg in model.legs]
        self.rows = np.array(legs).ravel()  # the legs' joint columns in u, leg by leg
        self.tau_rows = np.array([model.v_start[j] for j in model.joint_names])
        self.act = np.array([model.actuator_index[j] for j in model.joint_names])
        self.nq, self.nv, self.n = model.nq, model.nv, model.n_joints
        self.q_idx, self.v_idx = model.joint_q_indices, model.joint_v_indices
        self.observer = observer_layout(self.nv, self.rows.size)
        self.size = MEMORY.size + self.observer.size
        if backend == "native":
            self.filter = NativeStateEstimator(self.reference, model)
            native = native_model(model)

            def terms(q, v):
                t = native.terms(q, v)
                return t["M"], t["h"], t["J_feet_all"]
        else:
            self.filter = self.reference
            self.kinematics = LegKinematics()
            dynamics = DynamicsTerms(plant, model)

            def terms(q, v):
                t = dynamics.update(q, v)
                return t.M, t.h, t.J_feet_all

        self._terms = terms

    def initial_memory(self, q0: np.ndarray, v0: np.ndarray | None = None) -> np.ndarray:
        """The filter at (q0, v0) (v0 default: at rest), the observer not yet running."""
        return np.concatenate([self.filter.initial_memory(q0, v0), np.zeros(self.observer.size)])

    def output(self, memory: np.ndarray) -> EstimatorOutput:
        return self.filter.output(memory[: MEMORY.size])

    def step(
        self, memory, t: float, imu, q_j, qd_j, tau, schedule
    ) -> tuple[np.ndarray, EstimatorOutput, np.ndarray]:
        """One tick at time t: (memory, output, foot normal forces (4) the filter used)."""
        fm, om = memory[: MEMORY.size], memory[MEMORY.size :]
        q_j, qd_j = np.asarray(q_j, float), np.asarray(qd_j, float)
        tau, schedule = np.asarray(tau, float), np.asarray(schedule, float)
        om, forces = self._observe(om, t, fm, q_j, qd_j, tau)
        if self.backend == "native":
            fm, out = self.filter.step_encoders(fm, imu, q_j, qd_j, schedule, forces)
        else:
            if np.isfinite(q_j).all():
                p, J, Jw = self.kinematics(q_j)
            else:
                p, J, Jw = (
                    np.full((4, 3), np.nan),
                    np.full((4, 3, 3), np.nan),
                    np.full((4, 3, 3), np.nan),
                )
            fm, out = self.filter.step(
                fm, EstimatorInputs(np.asarray(imu, float), q_j, qd_j, p, J, Jw, schedule, forces)
            )
        return np.concatenate([fm, om]), out, forces

    def _observe(self, om, t, fm, q_j, qd_j, tau):
        """The momentum observer's tick (module docstring, 1.): (observer memory, f_z (4))."""
        L = self.observer
        om = om.copy()
        r = om[L.slice("r")]
        if np.isfinite(q_j).all() and np.isfinite(qd_j).all() and np.isfinite(tau).all():
            est = self.filter.output(fm)
            q, v = est.q.copy(), est.v.copy()
            q[self.q_idx], v[self.v_idx] = q_j, qd_j
            M, h, J_feet = self._terms(q, v)
            tau_u = np.zeros(self.nv)
            tau_u[self.tau_rows] = tau[self.act]
            t_prev = om[L.index("t")]
            if om[L.index("running")] and t > t_prev + 1e-9:
                dt = t - t_prev
                a = min(self.gain * dt, 1.0)
                M_prev = om[L.slice("M_rows")].reshape(self.rows.size, self.nv)
                raw = (
                    M_prev @ ((v - om[L.slice("u")]) / dt)
                    + om[L.slice("h")][self.rows]
                    - tau_u[self.rows]
                )
                r[:] = (1.0 - a) * r + a * raw
            elif om[L.index("running")] and t < t_prev - 1e-9:  # time went back: restart
                r[:] = 0.0
            om[L.index("running")], om[L.index("t")] = 1.0, t
            om[L.slice("M_rows")] = M[self.rows].ravel()
            om[L.slice("h")], om[L.slice("u")] = h, v
            om[L.slice("J_legs")] = np.array(
                [J_feet[3 * i : 3 * i + 3, self.rows[3 * i : 3 * i + 3]] for i in range(4)]
            ).ravel()
        forces = np.zeros(4)
        J_legs = om[L.slice("J_legs")].reshape(4, 3, 3)
        for i in range(4):
            try:
                f = np.linalg.solve(J_legs[i].T, r[3 * i : 3 * i + 3])
            except np.linalg.LinAlgError:  # (not yet running: no Jacobian)
                continue
            forces[i] = f[2] if np.isfinite(f).all() else 0.0
        return om, forces
