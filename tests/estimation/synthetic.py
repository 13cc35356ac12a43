"""Synthetic runs for the state estimator alone: a base moving on known trajectories, feet whose
contact points stay put (telescopic legs: the foot position in B is whatever keeps them there),
an IMU with the MTi-100 error model and the estimator stepped on it.

Each leg's Jacobian is the identity (q̇_leg = ṗ_B,foot), the feet do not rotate (no rolling), so
the kinematics are exact and every error the estimator makes comes from the IMU and from itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RollPitchYaw

from alma.common.so3 import matrix_from_wxyz, wxyz_from_matrix
from alma.estimation.estimator_layout import EstimatorConfig, EstimatorInputs
from alma.estimation.state_estimator import StateEstimator
from alma.robot.sensor_models import ImuSpec, imu_ideal_from_motion, imu_step, imu_turn_on_bias

R_BS = np.diag([-1.0, 1.0, -1.0])  # ANYmal B's imu_link: upside down
P_BS = np.array([0.038, 0.06245, 0.1837])
RADIUS = 0.031
FEET_B = np.array(
    [[0.33, 0.22, -0.5], [0.33, -0.22, -0.5], [-0.33, 0.22, -0.5], [-0.33, -0.22, -0.5]]
)
LEGS = np.arange(12).reshape(4, 3)
G = np.array([0.0, 0.0, -9.81])
DT = 1.0 / 400.0


@dataclass
class Motion:
    """The base at tick k: R_WB, p_WB, v_WB (no rotation rate: R_WB constant)."""

    R: np.ndarray
    p: np.ndarray
    v: np.ndarray


def estimator(config: EstimatorConfig | None = None) -> StateEstimator:
    return StateEstimator(config or EstimatorConfig(), R_BS, P_BS, RADIUS, LEGS)


def tilted(roll_deg=1.0, pitch_deg=-2.0, yaw_deg=40.0) -> np.ndarray:
    return RollPitchYaw(np.radians([roll_deg, pitch_deg, yaw_deg])).ToRotationMatrix().matrix()


def state_of(m: Motion) -> np.ndarray:
    """[q (25); v (24)] of the base (joints zero)."""
    q = np.zeros(25)
    q[0:4], q[4:7] = wxyz_from_matrix(m.R), m.p
    v = np.zeros(24)
    v[3:6] = m.v
    return np.concatenate([q, v])


class Run:
    """Steps an estimator through `motions` (one per tick) with contact points `contacts[k]`
    ((4, 3) world points, NaN rows for feet in the air) and an IMU of `spec`, seed `seed`."""

    def __init__(self, spec: ImuSpec, seed: int, config: EstimatorConfig | None = None):
        self.spec, self.seed = spec, seed
        self.est = estimator(config)
        self.bias = imu_turn_on_bias(spec, seed)
        self.memory = None
        self.prev = None
        self.k = 0
        self.feet_prev = None

    def inputs(self, m: Motion, contacts: np.ndarray) -> EstimatorInputs:
        R_WS = m.R @ R_BS
        v_S = m.v  # no rotation: every point of the base moves at v
        if self.prev is None:
            ideal = np.concatenate([R_WS.T @ (-G), np.zeros(3)])
        else:
            ideal = imu_ideal_from_motion(self.prev.R @ R_BS, R_WS, self.prev.v, v_S, DT, G)
        meas, self.bias = imu_step(self.spec, self.bias, self.k, ideal, self.seed)
        down = contacts.copy()
        in_air = np.isnan(down[:, 0])
        feet = np.where(
            in_air[:, None], FEET_B, (down + [0, 0, RADIUS] - m.p) @ m.R
        )  # sphere centres in B
        feet_dot = np.where(in_air[:, None], 0.0, -(m.v @ m.R))  # ṗ_B of a still contact point
        self.prev = m
        return EstimatorInputs(
            meas,
            np.zeros(18),
            np.concatenate([feet_dot.ravel(), np.zeros(6)]),
            feet,
            np.tile(np.eye(3), (4, 1, 1)),
            np.zeros((4, 3, 3)),
            (~in_air).astype(float),
            np.where(in_air, 0.0, 100.0),
        )

    def step(self, m: Motion, contacts: np.ndarray, u: EstimatorInputs | None = None):
        if self.memory is None:
            self.memory = self.est.initial_memory(*np.split(state_of(m), [25]))
        u = u if u is not None else self.inputs(m, contacts)
        self.k += 1
        self.memory, out = self.est.step(self.memory, u)
        return out


def standing_feet(p_WB: np.ndarray, R_WB: np.ndarray, ground_z: float) -> np.ndarray:
    """Contact points under the nominal feet of a base at (p, R), on the plane z = ground_z."""
    c = p_WB + FEET_B @ R_WB.T
    c[:, 2] = ground_z
    return c


def attitude_error_deg(q_est: np.ndarray, R_true: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) of R_trueᵀ R_est in degrees."""
    return np.degrees(RollPitchYaw(R_true.T @ matrix_from_wxyz(q_est)).vector())
