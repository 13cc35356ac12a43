"""Swing-leg trajectories (Drake ``PiecewisePolynomial``) and an early-touchdown rule.

A :class:`SwingTrajectory` moves a foot from its lift-off position to the planned foothold over
the swing ``[t_liftoff, t_touchdown]`` (world frame, metres, seconds). It is one 3-D
``PiecewisePolynomial.CubicHermite`` (C^1, exact values and velocities at the knots):

* x-y: a single cubic from (p_liftoff, v = 0) to (p_target, v = 0);
* z: lift-off height -> apex -> target height, vertical velocity ``liftoff_speed`` (up) at
  lift-off, 0 at the apex and ``touchdown_speed`` (down) at touchdown (both 0 by default); the
  apex is at ``t_liftoff + apex_phase * duration`` with height
  ``apex_z = max(ground_height, z_liftoff, z_target) + apex_height``. Each z piece is monotone
  (the end speeds are capped at 3 x the piece's mean slope), so the maximum height is exactly
  ``apex_z``. (With equal end heights, zero end speeds and ``apex_phase = 0.5`` the acceleration
  is continuous at the apex too.) Non-zero end speeds are for gaits with flight phases: the foot
  leaves and reaches the ground decidedly instead of creeping along it for the first and last
  tens of milliseconds of the swing (which eats the planned flight).

Outside the swing the trajectory holds: before lift-off p_liftoff, after touchdown the end point,
both with zero velocity and acceleration.

:meth:`SwingTrajectory.retarget` replans to a new foothold mid-swing, starting from the current
position and velocity (so position and velocity are continuous at ``t_now``; the acceleration
jumps) and keeping the touchdown time: x-y is a cubic from the current state to
(p_target_new, 0); z still passes through the (possibly updated) apex if ``t_now`` is before the
apex, else goes straight down to the new target height. Retargeting close to touchdown needs
large accelerations (~ 6 |dp| / remaining^2): ``min_remaining`` freezes the target instead.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

_MIN_DT = 1e-6  # knots closer than this are merged


def _p3(p, ground_height: float, name: str) -> np.ndarray:
    v = np.asarray(p, dtype=float).reshape(-1)
    if v.shape[0] == 2:
        v = np.array([v[0], v[1], ground_height])
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be a finite (x, y) or (x, y, z), got {p!r}")
    return v


class SwingTrajectory:
    """Swing foot trajectory; see the module docstring.

    ``p_liftoff`` (3,) world; ``p_target`` (3,) or (2,) (z = ``ground_height``); ``t_liftoff``
    absolute [s]; ``duration`` > 0 [s]; ``apex_height`` >= 0 [m] above
    ``max(ground_height, z_liftoff, z_target)``; ``apex_phase`` in (0, 1).
    """

    def __init__(
        self,
        p_liftoff,
        p_target,
        t_liftoff: float,
        duration: float,
        apex_height: float,
        ground_height: float = 0.0,
        apex_phase: float = 0.5,
        liftoff_speed: float = 0.0,
        touchdown_speed: float = 0.0,
        *,
        _start=None,
    ):
        if not (math.isfinite(duration) and duration > 0.0):
            raise ValueError(f"duration must be > 0, got {duration}")
        if not (math.isfinite(apex_height) and apex_height >= 0.0):
            raise ValueError(f"apex_height must be >= 0, got {apex_height}")
        if not 0.0 < apex_phase < 1.0:
            raise ValueError(f"apex_phase must be in (0, 1), got {apex_phase}")
        if not (math.isfinite(t_liftoff) and math.isfinite(ground_height)):
            raise ValueError("t_liftoff and ground_height must be finite")
        if not (
            math.isfinite(liftoff_speed)
            and liftoff_speed >= 0.0
            and math.isfinite(touchdown_speed)
            and touchdown_speed >= 0.0
        ):
            raise ValueError("liftoff_speed and touchdown_speed must be finite and >= 0")
        self.ground_height = float(ground_height)
        self.p_liftoff = _p3(p_liftoff, self.ground_height, "p_liftoff")
        self.p_target = _p3(p_target, self.ground_height, "p_target")
        self.t_liftoff = float(t_liftoff)
        self.duration = float(duration)
        self.t_touchdown = self.t_liftoff + self.duration
        self.apex_height = float(apex_height)
        self.apex_phase = float(apex_phase)
        self.t_apex = self.t_liftoff + self.apex_phase * self.duration
        self.apex_z = max(self.ground_height, self.p_liftoff[2], self.p_target[2]) + apex_height
        # Monotone cubic Hermite pieces: an end slope of at most 3 x the mean slope.
        rise = (self.apex_z - self.p_liftoff[2]) / max(self.t_apex - self.t_liftoff, _MIN_DT)
        fall = (self.apex_z - self.p_target[2]) / max(self.t_touchdown - self.t_apex, _MIN_DT)
        self.liftoff_speed = min(float(liftoff_speed), 3.0 * rise)
        self.touchdown_speed = min(float(touchdown_speed), 3.0 * fall)
        # Segment start: lift-off at rest, or (t_now, p_now, v_now) after a retarget.
        if _start is None:
            t0, p0, v0 = self.t_liftoff, self.p_liftoff, np.array([0.0, 0.0, self.liftoff_speed])
        else:
            t0, p0, v0 = _start
        self.t_segment_start = float(t0)
        self.trajectory = self._build(t0, np.asarray(p0, float), np.asarray(v0, float))

    def _build(self, t0: float, p0: np.ndarray, v0: np.ndarray) -> PiecewisePolynomial:
        t1, p1 = self.t_touchdown, self.p_target
        if t1 - t0 < _MIN_DT:  # nothing left to plan: a constant at the target
            return PiecewisePolynomial.FirstOrderHold([t0 - _MIN_DT, t0], np.column_stack([p1, p1]))
        xy = PiecewisePolynomial.CubicHermite(
            [t0, t1], np.column_stack([p0[:2], p1[:2]]), np.column_stack([v0[:2], np.zeros(2)])
        )
        breaks, pos, vel = [t0], [p0], [v0]
        if self.t_apex - t0 > _MIN_DT and t1 - self.t_apex > _MIN_DT:
            ta = self.t_apex  # x-y sampled from its cubic: the 3-knot Hermite reproduces it
            breaks.append(ta)
            pos.append(np.r_[xy.value(ta)[:, 0], self.apex_z])
            vel.append(np.r_[xy.EvalDerivative(ta, 1)[:, 0], 0.0])
        breaks.append(t1)
        pos.append(p1)
        vel.append(np.array([0.0, 0.0, -self.touchdown_speed]))
        return PiecewisePolynomial.CubicHermite(breaks, np.column_stack(pos), np.column_stack(vel))

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, acceleration), each (3,), at absolute time ``t``.

        Right-continuous at the knots. Before the start of a retargeted segment it returns the
        segment's start state (the superseded trajectory is not kept).
        """
        if t < self.t_segment_start and self.t_segment_start <= self.t_liftoff:
            return self.p_liftoff.copy(), np.zeros(3), np.zeros(3)
        if t >= self.t_touchdown:
            return self.p_target.copy(), np.zeros(3), np.zeros(3)
        tt = max(t, self.trajectory.start_time())
        pp = self.trajectory
        return (
            pp.value(tt)[:, 0].copy(),
            pp.EvalDerivative(tt, 1)[:, 0].copy(),
            pp.EvalDerivative(tt, 2)[:, 0].copy(),
        )

    def position(self, t: float) -> np.ndarray:
        return self.evaluate(t)[0]

    def phase(self, t: float) -> float:
        """Swing progress ``(t - t_liftoff) / duration`` clipped to [0, 1]."""
        return min(max((t - self.t_liftoff) / self.duration, 0.0), 1.0)

    def retarget(
        self,
        t_now: float,
        p_target_new,
        ground_height: float | None = None,
        min_remaining: float = 0.0,
    ) -> "SwingTrajectory":
        """New trajectory to ``p_target_new`` continuous in position & velocity at ``t_now``.

        Keeps lift-off time, touchdown time, apex height/phase (the apex height is recomputed
        for the new target height). Returns ``self`` (target unchanged) if fewer than
        ``min_remaining`` seconds of swing remain, or if the swing is over. ``t_now`` before
        lift-off simply plans a fresh swing from ``p_liftoff``. ``ground_height`` (default:
        unchanged) is also the z of a 2-D target.
        """
        gh = self.ground_height if ground_height is None else float(ground_height)
        remaining = self.t_touchdown - t_now
        if remaining <= max(min_remaining, _MIN_DT):
            return self
        kw = dict(
            t_liftoff=self.t_liftoff,
            duration=self.duration,
            apex_height=self.apex_height,
            ground_height=gh,
            apex_phase=self.apex_phase,
            liftoff_speed=self.liftoff_speed,
            touchdown_speed=self.touchdown_speed,
        )
        if t_now <= self.t_liftoff:
            return SwingTrajectory(self.p_liftoff, p_target_new, **kw)
        p, v, _ = self.evaluate(t_now)
        return SwingTrajectory(self.p_liftoff, p_target_new, **kw, _start=(t_now, p, v))


DEFAULT_TOUCHDOWN_FORCE = 40.0  # [N]; ANYmal-class robot (~ 55 kg): ~ 1/3 of a stance load


def detect_touchdown(
    phase: float,
    in_contact: bool,
    normal_force: float | None = None,
    min_phase: float = 0.5,
    force_threshold: float | None = DEFAULT_TOUCHDOWN_FORCE,
) -> bool:
    """Early-touchdown rule for a swinging foot.

    Returns True iff the swing has progressed far enough, ``phase >= min_phase`` (phase in
    [0, 1] of the current swing, e.g. ``GaitSchedule.phase(leg)``), **and** there is contact
    evidence: the measured contact flag ``in_contact`` is set, or the estimated normal force
    ``normal_force`` [N] is at least ``force_threshold`` (ignored if either is None). The phase
    gate rejects spurious contacts right after lift-off (the foot unloading, estimator lag);
    the nominal touchdown at phase 1 is the schedule's business, not this rule's. On True the
    caller reports it with ``GaitSchedule.report_touchdown(leg)``.
    """
    if not math.isfinite(phase) or phase < min_phase:
        return False
    if in_contact:
        return True
    return (
        normal_force is not None
        and force_threshold is not None
        and math.isfinite(normal_force)
        and normal_force >= force_threshold
    )
