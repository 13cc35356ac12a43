"""The gripper reference's pose math: ⊞ against the closed-form exponential map, B ↔ I frame
changes against finite differences of a moving base, and planned trajectories."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from alma.manipulation.gripper_trajectory import GripperTrajectory, GripperWaypoint
from alma.manipulation.pose_integration import (
    FRAME_B,
    FRAME_I,
    MotionReference,
    base_pose_and_twist,
    box_plus,
    change_frame,
    frame_index,
    from_world,
    quat_wxyz,
    reference_from_vector,
    reference_vector,
    to_world,
)


def rodrigues(theta) -> np.ndarray:
    """exp([θ]×) in closed form, written independently of Drake's AngleAxis."""
    theta = np.asarray(theta, float)
    a = np.linalg.norm(theta)
    K = np.array([[0, -theta[2], theta[1]], [theta[2], 0, -theta[0]], [-theta[1], theta[0], 0]]) / a
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


X0 = RigidTransform(RollPitchYaw(0.3, -0.5, 1.1), [0.6, -0.1, 0.45])


def test_box_plus_is_exact_for_a_constant_twist():
    w = np.array([0.4, -1.3, 0.7, 0.2, -0.05, 0.3])
    dt, n = 0.0025, 800  # 2 s at 400 Hz: 3.1 rad of rotation
    X = X0
    for _ in range(n):
        X = box_plus(X, w, dt)
    T = n * dt
    np.testing.assert_allclose(
        X.rotation().matrix(), rodrigues(T * w[:3]) @ X0.rotation().matrix(), atol=1e-12
    )
    np.testing.assert_allclose(X.translation(), X0.translation() + T * w[3:], atol=1e-12)


def test_box_plus_zero_twist_and_bad_shape():
    X = box_plus(X0, np.zeros(6), 0.01)
    assert X.IsExactlyEqualTo(RigidTransform(RotationMatrix() @ X0.rotation(), X0.translation()))
    with pytest.raises(ValueError, match="6 entries"):
        box_plus(X0, np.zeros(3), 0.01)


def _base(t: float):
    """A base moving with constant twist (zero acceleration): ω_WB, v_WB constant in W."""
    w, v = np.array([0.2, -0.1, 0.6]), np.array([0.5, 0.2, -0.1])
    R0 = RollPitchYaw(0.1, 0.05, -0.4).ToRotationMatrix()
    return RigidTransform(
        RotationMatrix(rodrigues(t * w)) @ R0, [0.1, 0.2, 0.5] + t * v
    ), np.concatenate([w, v])


def _relative(t: float) -> RigidTransform:
    """G relative to B, moving with a constant twist expressed in B."""
    w, v = np.array([-0.7, 0.3, 0.2]), np.array([0.1, -0.2, 0.15])
    return box_plus(X0, np.concatenate([w, v]), t), np.concatenate([w, v])


def _world_pose(t):
    X_WB, _ = _base(t)
    X_BG, _ = _relative(t)
    return X_WB @ X_BG


def test_to_world_matches_finite_differences_of_the_composed_motion():
    t, h = 0.4, 1e-5
    X_WB, V_WB = _base(t)
    X_BG, V_BG = _relative(t)
    ref_W = to_world(MotionReference(X_BG, V_BG, np.zeros(6)), X_WB, V_WB)
    assert ref_W.X.IsNearlyEqualTo(_world_pose(t), 1e-14)
    Xm, Xp = _world_pose(t - h), _world_pose(t + h)
    R = ref_W.X.rotation().matrix()
    dR = (Xp.rotation().matrix() - Xm.rotation().matrix()) / (2 * h)
    W = dR @ R.T
    np.testing.assert_allclose(ref_W.V[:3], [W[2, 1], W[0, 2], W[1, 0]], atol=1e-7)
    np.testing.assert_allclose(
        ref_W.V[3:], (Xp.translation() - Xm.translation()) / (2 * h), atol=1e-7
    )
    # [ω̇; v̇]: differences of the world twist (the base has no acceleration here).
    V = [
        to_world(MotionReference(_relative(s)[0], V_BG, np.zeros(6)), *_base(s)).V
        for s in (t - h, t + h)
    ]
    np.testing.assert_allclose(ref_W.A, (V[1] - V[0]) / (2 * h), atol=1e-7)


def test_from_world_inverts_to_world_and_change_frame_keeps_the_world_pose():
    X_WB, V_WB = _base(0.3)
    ref_B = MotionReference(
        X0, np.array([0.1, 0.2, -0.3, 0.4, -0.5, 0.6]), np.array([1.0, -2, 3, -4, 5, -6])
    )
    back = from_world(to_world(ref_B, X_WB, V_WB), X_WB, V_WB)
    assert back.X.IsNearlyEqualTo(ref_B.X, 1e-14)
    np.testing.assert_allclose(back.V, ref_B.V, atol=1e-14)
    np.testing.assert_allclose(back.A, ref_B.A, atol=1e-13)
    ref_I = MotionReference.still(X0)
    in_B = change_frame(ref_I, FRAME_I, FRAME_B, X_WB, V_WB)
    assert (X_WB @ in_B.X).IsNearlyEqualTo(X0, 1e-14)
    assert change_frame(ref_I, FRAME_I, FRAME_I, X_WB, V_WB) is ref_I


def test_reference_vector_layout_and_quaternion_hemisphere():
    ref = MotionReference(X0, np.arange(6.0), np.arange(6.0, 12.0))
    v = reference_vector(ref)
    assert v.shape == (19,)
    np.testing.assert_allclose(v[0:3], X0.translation())
    np.testing.assert_allclose(v[7:13], np.arange(6.0))
    np.testing.assert_allclose(v[13:19], np.arange(6.0, 12.0))
    assert reference_from_vector(v).X.IsNearlyEqualTo(X0, 1e-14)
    q = quat_wxyz(X0.rotation())
    np.testing.assert_allclose(quat_wxyz(X0.rotation(), previous=-q), -q)
    with pytest.raises(ValueError, match="19 entries"):
        reference_from_vector(np.zeros(7))


def test_frame_names_and_base_pose():
    assert frame_index("I") == FRAME_I and frame_index("B") == FRAME_B and frame_index(1) == FRAME_B
    with pytest.raises(ValueError, match="'I' .*'B'"):
        frame_index("W")
    q = np.concatenate([[np.cos(0.2), 0, 0, np.sin(0.2)], [1, 2, 3], np.zeros(18)])
    X_WB, V_WB = base_pose_and_twist(q, np.arange(24.0))
    assert X_WB.IsNearlyEqualTo(RigidTransform(RotationMatrix.MakeZRotation(0.4), [1, 2, 3]), 1e-14)
    np.testing.assert_allclose(V_WB, np.arange(6.0))


# ---- planned trajectories ----------------------------------------------------------------


def _waypoints():
    return [
        GripperWaypoint(0.5, [0, 0, 0], [0, 0, 0]),
        GripperWaypoint(1.5, [0.1, -0.05, 0.2], [0, 20, 30]),
        GripperWaypoint(2.5, [0.2, 0.1, 0.1], [-10, 0, 60]),
    ]


def test_trajectory_passes_through_its_waypoints_and_holds_outside():
    traj = GripperTrajectory.from_waypoints(_waypoints(), frame="B")
    assert traj.frame == FRAME_B and (traj.start_time, traj.end_time) == (0.5, 2.5)
    for wp in _waypoints():
        assert traj.evaluate(wp.t).X.IsNearlyEqualTo(wp.pose(), 1e-12)
    for t in (0.0, 3.0):
        ref = traj.evaluate(t)
        np.testing.assert_array_equal(ref.V, np.zeros(6))
        np.testing.assert_array_equal(ref.A, np.zeros(6))
    assert traj.evaluate(3.0).X.IsNearlyEqualTo(_waypoints()[-1].pose(), 1e-12)


def test_trajectory_twist_is_the_derivative_of_its_pose():
    traj = GripperTrajectory.from_waypoints(_waypoints())
    t, h = 1.2, 1e-6
    ref, m, p = traj.evaluate(t), traj.evaluate(t - h), traj.evaluate(t + h)
    W = (p.X.rotation().matrix() - m.X.rotation().matrix()) / (2 * h) @ ref.X.rotation().matrix().T
    np.testing.assert_allclose(ref.V[:3], [W[2, 1], W[0, 2], W[1, 0]], atol=1e-6)
    np.testing.assert_allclose(
        ref.V[3:], (p.X.translation() - m.X.translation()) / (2 * h), atol=1e-6
    )
    np.testing.assert_allclose(ref.A[3:], (p.V[3:] - m.V[3:]) / (2 * h), atol=1e-5)


def test_relative_trajectory_starts_at_its_anchor():
    traj = GripperTrajectory.from_waypoints(_waypoints(), relative=True)
    assert traj.evaluate(0.5, X0).X.IsNearlyEqualTo(X0, 1e-12)
    end = traj.evaluate(2.5, X0).X
    wp = _waypoints()[-1].pose()
    assert end.IsNearlyEqualTo(
        RigidTransform(wp.rotation() @ X0.rotation(), X0.translation() + wp.translation()), 1e-12
    )
    with pytest.raises(ValueError, match="anchor"):
        traj.evaluate(1.0)


def test_trajectory_rejects_bad_waypoints():
    with pytest.raises(ValueError, match="≥ 2 waypoints"):
        GripperTrajectory([0.0], [X0])
    with pytest.raises(ValueError, match="strictly increasing"):
        GripperTrajectory([0.0, 0.0], [X0, X0])
    with pytest.raises(ValueError, match="'I' .*'B'"):
        GripperTrajectory([0.0, 1.0], [X0, X0], frame="G")
