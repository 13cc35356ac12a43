"""A planned gripper trajectory through waypoints (the paper's "gripper motion planner", III-A).

Positions are interpolated by a C² cubic `PiecewisePolynomial` with zero end velocities and
accelerations; orientations by `PiecewiseQuaternionSlerp` (constant angular velocity within a
segment, expressed in the trajectory's frame F). Waypoints are poses X_FG in F ∈ {I, B}.

A `relative` trajectory's waypoints are offsets from an anchor pose X_A captured when the
trajectory starts (the reference at that moment), applied like `alma/control/reference_plan.py`
does: p(t) = p_A + Δp(t), R(t) = R_Δ(t) R_A. With a first waypoint of zero offset it starts
exactly where the reference is, so it never jumps.
"""

# No `from __future__ import annotations`: yaml_load_typed reads these field types at runtime.

from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.trajectories import PiecewisePolynomial, PiecewiseQuaternionSlerp

from alma.manipulation.pose_integration import MotionReference, frame_index


@dataclass
class GripperWaypoint:
    """The gripper pose at time t: position (m) and roll-pitch-yaw (deg) in the trajectory's frame
    (offsets from the anchor pose for a relative trajectory)."""

    t: float = 0.0
    xyz: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def pose(self) -> RigidTransform:
        return RigidTransform(RollPitchYaw(np.radians(self.rpy_deg)), np.asarray(self.xyz, float))


class GripperTrajectory:
    """X_FG(t), its twist [ω; v] and acceleration [ω̇; v̇] through waypoints (t_i, X_i)."""

    def __init__(
        self, times, poses: list[RigidTransform], frame: str | int = "I", relative: bool = False
    ):
        times = np.asarray(times, float)
        if len(times) < 2 or len(times) != len(poses):
            raise ValueError(
                f"a gripper trajectory needs ≥ 2 waypoints with one time each, got "
                f"{len(times)} times and {len(poses)} poses"
            )
        if not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
            raise ValueError(f"waypoint times must be finite and strictly increasing, got {times}")
        P = np.array([X.translation() for X in poses]).T
        if not np.all(np.isfinite(P)):
            raise ValueError("waypoint positions must be finite")
        self.frame = frame_index(frame)
        self.relative = bool(relative)
        self.start_time, self.end_time = float(times[0]), float(times[-1])
        self._position = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
            times, P, np.zeros(3), np.zeros(3)
        )
        self._rotation = PiecewiseQuaternionSlerp(
            list(times), [X.rotation().ToQuaternion() for X in poses]
        )

    @classmethod
    def from_waypoints(
        cls, waypoints: list[GripperWaypoint], frame: str | int = "I", relative: bool = False
    ) -> "GripperTrajectory":
        wps = sorted(waypoints, key=lambda w: w.t)
        return cls([w.t for w in wps], [w.pose() for w in wps], frame, relative)

    def is_active(self, t: float) -> bool:
        return self.start_time <= t <= self.end_time

    def evaluate(self, t: float, anchor: RigidTransform | None = None) -> MotionReference:
        """The reference at t (clamped to the waypoint times; still outside them). `anchor` is
        required for a relative trajectory and ignored otherwise."""
        if self.relative and anchor is None:
            raise ValueError("a relative gripper trajectory needs its anchor pose")
        tc = min(max(t, self.start_time), self.end_time)
        p = self._position.value(tc)[:, 0]
        R = self._rotation.orientation(tc)
        V, A = np.zeros(6), np.zeros(6)
        if self.start_time <= t < self.end_time:
            V = np.concatenate(
                [
                    np.ravel(self._rotation.angular_velocity(tc)),
                    self._position.EvalDerivative(tc, 1)[:, 0],
                ]
            )
            A = np.concatenate(
                [
                    np.ravel(self._rotation.angular_acceleration(tc)),
                    self._position.EvalDerivative(tc, 2)[:, 0],
                ]
            )
        R = RotationMatrix(R)
        if self.relative:
            return MotionReference(
                RigidTransform(R @ anchor.rotation(), anchor.translation() + p), V, A
            )
        return MotionReference(RigidTransform(R, p), V, A)
