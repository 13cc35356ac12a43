"""Scripted whole-body references (a scenario's `references:`): offsets from the first measured
configuration as smooth sinusoids and gripper waypoints, with analytic derivatives.

Offsets are added to the "hold" references captured at the first tick: COM and gripper
positions in the world frame W; torso and gripper rotations as roll-pitch-yaw offsets applied
in W (R_des = R_rpy(offset) R_0). Sinusoids ramp in with a quintic smoothstep so references
start with zero velocity and acceleration. Waypoints are interpolated by
`PiecewisePolynomial` (positions, C² cubic) and `PiecewiseQuaternionSlerp` (rotations).
"""

from dataclasses import dataclass, field

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.trajectories import PiecewisePolynomial, PiecewiseQuaternionSlerp

from alma.control.references import Orientation, Trajectory3, WbcReferences


@dataclass
class Sinusoid:
    """s(t) A sin(2π f τ + φ), τ = t − t_start, for t in [t_start, t_end].

    s ramps 0 → 1 over `ramp_s` after t_start and back 1 → 0 over `ramp_out_s` before t_end
    (quintic smoothsteps), so the offset starts and ends with zero velocity and acceleration.
    """

    amplitude: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    frequency_hz: float = 0.0
    phase_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    t_start: float = 0.0
    t_end: float = 1e9
    ramp_s: float = 1.0
    ramp_out_s: float = 0.0


@dataclass
class Waypoint:
    """A gripper waypoint at time t: offsets from the initial gripper pose (world frame)."""

    t: float = 0.0
    xyz: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])


@dataclass
class WrenchPhase:
    """From time t on: gripper mode and commanded contact wrench w_ref = [moment; force]."""

    t: float = 0.0
    mode: str = "motion"  # "motion" | "wrench"
    wrench: list[float] = field(default_factory=lambda: [0.0] * 6)
    gripper_contact: bool = False


@dataclass
class ReferencePlan:
    com: list[Sinusoid] = field(default_factory=list)
    torso_height: list[Sinusoid] = field(default_factory=list)  # amplitude[0] is used
    torso_rpy: list[Sinusoid] = field(default_factory=list)
    gripper_position: list[Sinusoid] = field(default_factory=list)
    gripper_rpy: list[Sinusoid] = field(default_factory=list)
    gripper_waypoints: list[Waypoint] = field(default_factory=list)
    gripper_phases: list[WrenchPhase] = field(default_factory=list)

    @property
    def is_empty(self) -> bool:
        return not any(getattr(self, f) for f in self.__dataclass_fields__)


def _smoothstep(x: float) -> tuple[float, float, float]:
    """Quintic 10x³ − 15x⁴ + 6x⁵ and its first two derivatives (x clipped to [0, 1])."""
    if x <= 0:
        return 0.0, 0.0, 0.0
    if x >= 1:
        return 1.0, 0.0, 0.0
    return (
        x**3 * (10 - 15 * x + 6 * x * x),
        30 * x * x * (1 - x) ** 2,
        60 * x * (1 - x) * (1 - 2 * x),
    )


def _ramp(x: float, duration: float) -> tuple[float, float, float]:
    """Smoothstep over `duration` seconds and its time derivatives (1 when duration ≤ 0)."""
    if duration <= 0:
        return 1.0, 0.0, 0.0
    r, dr, ddr = _smoothstep(x / duration)
    return r, dr / duration, ddr / duration**2


def _prepared(s: Sinusoid, n: int = 3) -> tuple:
    """(s, A, φ [rad], ω): a sinusoid's per-axis arrays, computed once per planner."""
    A = np.resize(np.asarray(s.amplitude, float), n)
    phi = np.radians(np.resize(np.asarray(s.phase_deg, float), n))
    return s, A, phi, 2 * np.pi * s.frequency_hz


def sinusoids(terms: list[Sinusoid], t: float, n: int = 3) -> np.ndarray:
    """(3, n) value, first and second time derivative of the sum of the sinusoids."""
    return _sum(t, [_prepared(s, n) for s in terms], n)


def _sum(t: float, prepared: list[tuple], n: int = 3) -> np.ndarray:
    """`sinusoids` of `_prepared` terms."""
    out = np.zeros((3, n))
    for s, A, phi, w in prepared:
        if t < s.t_start or t > s.t_end:
            continue
        tau = t - s.t_start
        r, dr, ddr = _ramp(tau, s.ramp_s)
        if s.ramp_out_s > 0:
            o, do, ddo = _ramp(s.t_end - t, s.ramp_out_s)
            do, ddo = -do, ddo  # d/dt of a function of (t_end − t)
            r, dr, ddr = r * o, dr * o + r * do, ddr * o + 2 * dr * do + r * ddo
        sin, cos = np.sin(w * tau + phi), np.cos(w * tau + phi)
        f, df, ddf = A * sin, A * w * cos, -A * w * w * sin
        out[0] += r * f
        out[1] += dr * f + r * df
        out[2] += ddr * f + 2 * dr * df + r * ddf
    return out


def _rpy_offset(rpy: np.ndarray, R0: RotationMatrix) -> Orientation:
    """R_des = R_rpy R_0; ω and ω̇ of R_rpy (W) from the rpy rates via Drake's maps."""
    r = RollPitchYaw(rpy[0])
    R = r.ToRotationMatrix() @ R0
    w = r.CalcAngularVelocityInParentFromRpyDt(rpy[1])
    # Drake maps α -> rpÿ affinely, rpÿ = N⁻¹(α − Ṅ rpẏ); invert it: α = N (rpÿ − rpÿ|α=0).
    N = np.column_stack([r.CalcAngularVelocityInParentFromRpyDt(e) for e in np.eye(3)])
    dw = N @ (rpy[2] - r.CalcRpyDDtFromRpyDtAndAngularAccelInParent(rpy[1], np.zeros(3)))
    q = R.ToQuaternion()
    return Orientation(np.array([q.w(), q.x(), q.y(), q.z()]), np.asarray(w), np.asarray(dw))


class ReferencePlanner:
    """Evaluates a `ReferencePlan` on top of the hold references captured at t = 0."""

    SINUSOIDS = ("com", "torso_height", "torso_rpy", "gripper_position", "gripper_rpy")

    def __init__(self, plan: ReferencePlan):
        self.plan = plan
        self._sin = {k: [_prepared(s) for s in getattr(plan, k)] for k in self.SINUSOIDS}
        self._phases = sorted(plan.gripper_phases, key=lambda ph: ph.t)
        # (kind, hold quaternion) -> the constant orientation of an rpy offset with no terms
        self._constant: dict = {}
        self._splines: dict = {}  # (hold gripper p, quat) -> the waypoint splines
        self._waypoints = None
        if plan.gripper_waypoints:
            wps = sorted(plan.gripper_waypoints, key=lambda w: w.t)
            if len(wps) < 2:
                raise ValueError("references.gripper_waypoints: need at least 2 waypoints")
            self._waypoints = wps

    def _build_waypoints(self, hold: WbcReferences):
        wps = self._waypoints
        times = [w.t for w in wps]
        p0 = hold.gripper_p.p
        xyz = np.array([p0 + np.asarray(w.xyz, float) for w in wps]).T
        pos = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
            times, xyz, np.zeros(3), np.zeros(3)
        )
        R0 = RotationMatrix(_quat(hold.gripper_R.quat))
        rots = [
            (RollPitchYaw(np.radians(w.rpy_deg)).ToRotationMatrix() @ R0).ToQuaternion()
            for w in wps
        ]
        return pos, PiecewiseQuaternionSlerp(times, rots), times

    def _offset(self, kind: str, t: float, quat: np.ndarray) -> Orientation:
        """`_rpy_offset` of the `kind` sinusoids on R_0 = R(quat); with no terms it is a
        function of quat alone (the hold's, fixed), computed once."""
        if self._sin[kind]:
            return _rpy_offset(_sum(t, self._sin[kind]), RotationMatrix(_quat(quat)))
        key = (kind, quat.tobytes())
        o = self._constant.get(key)
        if o is None:
            o = self._constant[key] = _rpy_offset(np.zeros((3, 3)), RotationMatrix(_quat(quat)))
        return Orientation(o.quat.copy(), o.w.copy(), o.dw.copy())

    def evaluate(self, t: float, hold: WbcReferences) -> "WbcReferences":
        sin = self._sin
        com = _sum(t, sin["com"])
        h = _sum(t, sin["torso_height"])[:, 0]
        torso = self._offset("torso_rpy", t, hold.torso.quat)
        gp = _sum(t, sin["gripper_position"])
        gR = self._offset("gripper_rpy", t, hold.gripper_R.quat)
        gripper_p = Trajectory3(hold.gripper_p.p + gp[0], gp[1], gp[2])
        if self._waypoints is not None:
            # the splines are a function of the hold's gripper pose alone: memoised on it, so
            # two Contexts with different holds each get their own (no state outside a Context)
            key = (hold.gripper_p.p.tobytes(), np.asarray(hold.gripper_R.quat).tobytes())
            traj = self._splines.get(key)
            if traj is None:
                traj = self._splines[key] = self._build_waypoints(hold)
            pos, rot, times = traj
            tc = min(max(t, times[0]), times[-1])
            moving = times[0] <= t <= times[-1]
            gripper_p = Trajectory3(
                pos.value(tc)[:, 0] + gp[0],
                (pos.EvalDerivative(tc, 1)[:, 0] if moving else 0) + gp[1],
                (pos.EvalDerivative(tc, 2)[:, 0] if moving else 0) + gp[2],
            )
            q = rot.orientation(tc)
            w = rot.angular_velocity(tc) if moving else np.zeros(3)
            dw = rot.angular_acceleration(tc) if moving else np.zeros(3)
            gR = Orientation(
                np.array([q.w(), q.x(), q.y(), q.z()]),
                np.asarray(w).reshape(3),
                np.asarray(dw).reshape(3),
            )
        contact = hold.contact.copy()
        wrench, mode = hold.gripper_wrench.copy(), hold.gripper_mode
        for phase in self._phases:
            if t >= phase.t:
                mode = 1 if phase.mode == "wrench" else 0
                wrench = np.asarray(phase.wrench, float)
                contact[-1] = phase.gripper_contact
        return WbcReferences(
            contact=contact,
            com=Trajectory3(hold.com.p + com[0], com[1], com[2]),
            height=np.array([hold.height[0] + h[0], h[1], h[2]]),
            torso=torso,
            feet=hold.feet,
            gripper_p=gripper_p,
            gripper_R=gR,
            gripper_wrench=wrench,
            gripper_mode=mode,
        )


def _quat(q):

    q = np.asarray(q, float)
    return Quaternion(q / np.linalg.norm(q))
