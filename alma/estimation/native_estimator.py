"""The compiled state estimator (`alma._native.StateEstimatorCore`) behind the reference's API.

`NativeStateEstimator(reference, model)` runs the tick of `StateEstimator` (the numpy filter,
which stays the reference: the agreement tests hold them to 1e-9) in C++: the same memory
vector (`estimator_layout.MEMORY`), the same constants (resolved once by the reference's
`__init__` and handed over, `native_params`), the same outputs. With a `RobotModel` it also
computes the leg kinematics itself (Pinocchio on the very URDF the plant loads):
`step_encoders(memory, imu, q_j, q̇_j, schedule, f_z)` is a whole tick from the raw sensors in
one call.
"""

from __future__ import annotations

import numpy as np

from alma.control.native_model import load_native, robot_index, scaled_urdf
from alma.estimation.estimator_layout import BOOK, MEMORY, STATUS, EstimatorInputs, EstimatorOutput
from alma.estimation.state_estimator import StateEstimator


def native_params(est: StateEstimator) -> dict:
    """The reference's resolved constants, as `StateEstimatorCore` takes them."""
    c = est.config
    return {
        "dt": est.dt,
        "g": [float(x) for x in est.g],
        "q_diag": [float(x) for x in est._q_diag],
        "q_foot": float(est._q_foot),
        "Rv": est._Rv.ravel().tolist(),
        "Rp": est._Rp.ravel().tolist(),
        "sq2": float(est._sq2),
        "sqd2": float(est._sqd2),
        "gate": [float(x) for x in est._gate],
        "p0_diag": [float(x) for x in est.initial_covariance_diagonal()],
        "radius": est.radius,
        "foot_stiffness": float(c.foot_stiffness),
        "ground_sink_rate": float(c.ground_sink_rate),
        "ground_compliance": float(c.ground_compliance),
        "ground_settling_time": float(c.ground_settling_time),
        "stance_force_threshold": float(c.stance_force_threshold),
        "stance_force_fraction": float(c.stance_force_fraction),
        "robot_weight": float(c.robot_weight),
        "uncertain_trust": float(c.uncertain_trust),
        "trust_ramp_s": float(c.trust_ramp_s),
        "slip_gate": float(c.slip_gate),
        "divergence_ticks": int(c.divergence_ticks),
        "divergence_velocity_sigma": float(c.divergence_velocity_sigma),
        "divergence_attitude_sigma": float(c.divergence_attitude_sigma),
        "max_xy_sigma": float(c.max_xy_sigma),
        "max_yaw_sigma": float(c.max_yaw_sigma),
    }


def _f64(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float)


class NativeStateEstimator:
    """`StateEstimator`'s interface (initial_memory, step, output) on the compiled core."""

    def __init__(self, reference: StateEstimator, model=None):

        self.reference = reference
        self.config = reference.config
        self.n_joints = reference.n_joints
        xml, index = (
            (scaled_urdf(model.urdf, None), robot_index(model))
            if model is not None
            else (None, None)
        )
        self.core = load_native().StateEstimatorCore(
            native_params(reference),
            _f64(reference.R_BS),
            _f64(reference.p_BS),
            reference.leg_joints.tolist(),
            reference.n_joints,
            xml,
            index,
        )
        if (
            self.core.memory_size != MEMORY.size
            or [n for n, _ in self.core.book_layout] != list(BOOK.names)
            or list(self.core.status_names) != list(STATUS.names)
        ):
            raise RuntimeError(
                "alma._native's estimator layout differs from estimator_layout (make native)"
            )
        self.has_kinematics = model is not None

    def initial_memory(self, q0: np.ndarray, v0: np.ndarray | None = None) -> np.ndarray:
        v0 = np.zeros(6 + self.n_joints) if v0 is None else v0
        return self.core.initial_memory(_f64(q0), _f64(v0))

    @staticmethod
    def _output(res) -> EstimatorOutput:
        return EstimatorOutput(res[-4], res[-3], res[-2], res[-1])

    def step(self, memory: np.ndarray, u: EstimatorInputs) -> tuple[np.ndarray, EstimatorOutput]:
        res = self.core.step(
            _f64(memory),
            _f64(u.imu),
            _f64(u.joint_positions),
            _f64(u.joint_velocities),
            _f64(u.foot_positions),
            _f64(u.foot_jacobians),
            _f64(u.foot_rotational_jacobians),
            _f64(u.contact_schedule),
            _f64(u.foot_force_z),
        )
        return res[0], self._output(res)

    def step_encoders(
        self, memory, imu, joint_positions, joint_velocities, contact_schedule, foot_force_z
    ):
        """One tick from the raw sensors (the leg kinematics in the core)."""
        res = self.core.step_encoders(
            _f64(memory),
            _f64(imu),
            _f64(joint_positions),
            _f64(joint_velocities),
            _f64(contact_schedule),
            _f64(foot_force_z),
        )
        return res[0], self._output(res)

    def leg_kinematics(self, joint_positions: np.ndarray):
        """(foot centres in B (4, 3), ∂/∂q_leg (4, 3, 3), foot angular-rate Jacobians (4, 3, 3))."""
        return self.core.leg_kinematics(_f64(joint_positions))

    def output(self, memory: np.ndarray) -> EstimatorOutput:
        return EstimatorOutput(*self.core.output(_f64(memory)))
