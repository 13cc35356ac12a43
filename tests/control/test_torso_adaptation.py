"""The torso orientation adaptation task of eq. (3), exact maths (`tasks._torso_adaptation`):
ᴮω_des is the minimum-norm ω with ω × ᴮr_BS = k_p ᴮr̂_SG (up to the part along r_BS), its yaw
turns the base towards a target beside it, and a given ratio c replaces ω_z by c·ω_x."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from alma.control.tasks import _torso_adaptation

finite = st.floats(-1.0, 1.0, allow_nan=False)
vec3 = st.tuples(finite, finite, finite).map(np.array)


def omega_des(R, p_WB, r_BS, p_WG, w_B, kp=0.7, kd=3.0, ratio=None):
    """ᴮω_des that the task asks for: b = k_d(ω_des − ᴮω), so ω_des = b/k_d + ᴮω."""
    t = SimpleNamespace(
        R_WB=R,
        p_WB=p_WB,
        p_WS=p_WB + R @ r_BS,
        X_WG=RigidTransform(p_WG),
        u=np.concatenate([R @ w_B, np.zeros(3)]),
    )
    k = SimpleNamespace(t=t, cfg=SimpleNamespace(adaptation_yaw_ratio=ratio))
    v = SimpleNamespace(A=np.zeros((3, 9)), b=np.zeros(3))
    _torso_adaptation(v, k, SimpleNamespace(kp=kp, kd=kd))
    np.testing.assert_array_equal(v.A[:, :3], R.T)  # J_Br = R_WBᵀ [I 0]
    return v.b / kd + R.T @ (R @ w_B), kp * (R.T @ (p_WG - t.p_WS))


@settings(max_examples=200, deadline=None)
@given(rpy=vec3, r_BS=vec3, p_WG=vec3, w_B=vec3)
def test_min_norm_omega_moves_the_shoulder_towards_the_gripper(rpy, r_BS, p_WG, w_B):
    R = RotationMatrix(RollPitchYaw(rpy)).matrix()
    r_BS = r_BS + np.array([0.3, 0.0, 0.05])  # away from B
    p_WB = np.array([0.0, 0.0, 0.5])
    w, v = omega_des(R, p_WB, r_BS, p_WG + np.array([1.5, 0.0, 0.0]), w_B)
    v_hat = v / np.linalg.norm(v) * 0.7
    v_perp = v_hat - r_BS * (r_BS @ v_hat) / (r_BS @ r_BS)
    np.testing.assert_allclose(np.cross(w, r_BS), v_perp, atol=1e-12)  # ω × r_BS = v_S,des⊥
    assert abs(w @ r_BS) <= 1e-12 * np.linalg.norm(w)  # minimum norm: no spin about r_BS


@settings(max_examples=100, deadline=None)
@given(p_WG=vec3, x_S=st.floats(0.1, 0.5), z_S=st.floats(0.02, 0.3))
def test_yaw_is_the_roll_scaled_by_minus_x_over_z(p_WG, x_S, z_S):
    """A shoulder on the sagittal plane: ω_z = (−x_S/z_S) ω_x, the paper's ω_z ∝ ω_x."""
    w, _ = omega_des(np.eye(3), np.zeros(3), np.array([x_S, 0.0, z_S]), p_WG * 2, np.zeros(3))
    np.testing.assert_allclose(w[2], -x_S / z_S * w[0], rtol=1e-12, atol=1e-15)


def test_a_target_to_the_left_turns_the_base_left():
    """ANYmal's shoulder (0.31 m ahead, 6 cm up); a target on the ground to the left: yaw > 0,
    roll < 0 (the left side down), and a fixed c = +0.5 would turn the base right."""
    r_BS, p_WG = np.array([0.31, 0.0, 0.06]), np.array([0.0, 0.95, -0.45])
    w, _ = omega_des(np.eye(3), np.zeros(3), r_BS, p_WG, np.zeros(3))
    assert w[2] > 0.0 and w[0] < 0.0
    w_c, _ = omega_des(np.eye(3), np.zeros(3), r_BS, p_WG, np.zeros(3), ratio=0.5)
    np.testing.assert_allclose(w_c, [w[0], w[1], 0.5 * w[0]], rtol=1e-12)
    assert w_c[2] < 0.0
