"""A simulated human collaborator (sim only, Fig. 6): holds a scene object (the box the robot
carries) and walks along a path, pulling the object towards the hand through a spring-damper —
the human's arm. The force goes through the station's `sim_applied_spatial_force` port; the
controller never sees it except through its own estimate of the gripper force.

    human:
      object: box                  # the scene object held
      grip_point: [0.15, 0, 0]     # m, in the object's body frame (where the human holds it)
      stiffness: 250.0             # N/m of the arm (horizontal)
      path:                        # the hand's target: offsets (m, world x-y) from the grip point
        - {t: 2.0, xy: [0.0, 0.0]} #   at the first time, linearly interpolated, held after the last
        - {t: 6.0, xy: [0.8, 0.0]}
        - {t: 10.0, xy: [0.8, 0.6]}

Until the path's first time the human goes along with the object (no force); from then on the
hand follows the path (piecewise linear in time) from where it held the object then, offset by
the first point's xy. The force on the object at the grip point
is F = K (p_hand − p_grip) + D (v_hand − v_grip), horizontal, limited to `max_force`; with
`support_stiffness` the human also holds its end up (the paper's box is carried "together"):
F_z = K_z (z_0 − z_grip) − D_z ż_grip. The force passes through a first-order lag of
`time_constant` (arm and muscles); v_grip is the grip point's finite-difference velocity.

Lifting together (`lift_height` > 0; the box starts on a table). The human holds nothing until
the box leaves the table (its origin `lift_trigger` above where it started: the robot lifts its
end), then lifts its own end with it: over `lift_duration` its hand's height set point rises
smoothly, z* = z_0 + h σ(s) (σ = 3s² − 2s³, s = (t − t_lift)/T), and it takes its share of the
weight, F_z = σ(s) ρ m g + K_z (z* − z_grip) − D_z ż_grip, clipped to ±`max_support` (ρ =
`share`, m the box's mass: the human feels it, the robot is not told it). K_z is a human arm's
endpoint stiffness: a few hundred N/m for a relaxed arm (Mussa-Ivaldi, Hogan & Bizzi 1985,
J. Neurosci. 5(10):2732; Perreault et al. 2001, J. Biomech.), so the spring alone would need the
box 10 cm below z* to hold its end up: the weight is carried by the feedforward share and by the
robot. After the path's last point the human goes along with the box: its hand (x, y and z*)
follows the grip point (time constant `follow_time_constant`), and its share fades as the box
comes down to the height it was lifted from, ρ m g · clip((z_grip − z_0)/h, 0, 1): the robot
leads the placing; the human lets go when the box is down.
"""

# No `from __future__ import annotations`: yaml_load_typed reads these field types at runtime.

from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem


@dataclass
class PathPoint:
    t: float = 0.0  # s
    xy: list[float] = field(
        default_factory=lambda: [0.0, 0.0]
    )  # m, offset from the grip point at t = 0


@dataclass
class HumanPull:
    object: str = "box"  # the scene object's name
    grip_point: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # m, object body frame
    path: list[PathPoint] = field(default_factory=list)
    stiffness: float = 250.0  # N/m
    damping: float = 40.0  # N·s/m
    max_force: float = 60.0  # N (horizontal)
    # Carrying together: the human also holds its end up, at the height it had at t = 0, with this
    # vertical stiffness (N/m; 0 = the robot carries the whole weight) and damping.
    support_stiffness: float = 0.0
    support_damping: float = 40.0  # N·s/m
    max_support: float = 80.0  # N
    time_constant: float = 0.05  # s
    rate_hz: float = 500.0
    # Lifting together from a table (`lift_height` > 0, module docstring): how high the human
    # lifts its end (m), over how long (s), its share ρ of the weight, when it starts (m of rise).
    lift_height: float = 0.0
    lift_duration: float = 2.0
    share: float = 0.5
    lift_trigger: float = 0.01
    follow_time_constant: float = 0.3  # s: after the path, the hand follows the box

    def problems(self) -> list[tuple[str, str]]:
        out = []
        if len(self.grip_point) != 3:
            out.append(("grip_point", f"needs 3 values, got {len(self.grip_point)}"))
        ts = [p.t for p in self.path]
        if any(len(p.xy) != 2 for p in self.path):
            out.append(("path", "every point needs xy: [x, y]"))
        if any(b <= a for a, b in zip(ts, ts[1:])):
            out.append(("path", f"times must increase, got {ts}"))
        if self.support_stiffness < 0 or self.support_damping < 0 or self.max_support < 0:
            out.append(
                ("support_stiffness", "support stiffness, damping and max_support must be >= 0")
            )
        for name in ("stiffness", "max_force", "rate_hz"):
            if not getattr(self, name) > 0:
                out.append((name, f"must be > 0, got {getattr(self, name)}"))
        if self.damping < 0 or self.time_constant < 0:
            out.append(("damping", "damping and time_constant must be >= 0"))
        if self.lift_height < 0 or not 0 <= self.share <= 1:
            out.append(("lift_height", "lift_height must be >= 0 and share in [0, 1]"))
        if self.lift_height > 0 and not (
            self.lift_duration > 0 and self.lift_trigger > 0 and self.follow_time_constant > 0
        ):
            out.append(
                ("lift_duration", "lift_duration, lift_trigger, follow_time_constant must be > 0")
            )
        return out


def hand_offset(path: list[PathPoint], t: float) -> tuple[np.ndarray, np.ndarray]:
    """(offset, velocity) of the hand target at t along the piecewise-linear path."""
    if not path:
        return np.zeros(2), np.zeros(2)
    ts = np.array([p.t for p in path], float)
    xy = np.array([p.xy for p in path], float)
    if t <= ts[0]:
        return xy[0].copy(), np.zeros(2)
    if t >= ts[-1]:
        return xy[-1].copy(), np.zeros(2)
    k = int(np.searchsorted(ts, t, side="right")) - 1
    s = (t - ts[k]) / (ts[k + 1] - ts[k])
    v = (xy[k + 1] - xy[k]) / (ts[k + 1] - ts[k])
    return xy[k] + s * (xy[k + 1] - xy[k]), v


def smoothstep(s: float) -> float:
    """σ(s) = 3s² − 2s³ on [0, 1] (clipped)."""
    s = min(1.0, max(0.0, s))
    return s * s * (3.0 - 2.0 * s)


def lift_support(
    c: HumanPull, z_set: float, z_grip: float, vz_grip: float, weight_share: float
) -> float:
    """F_z = weight_share + K_z (z* − z_grip) − D_z ż_grip, clipped to ±max_support."""
    fz = weight_share + c.support_stiffness * (z_set - z_grip) - c.support_damping * vz_grip
    return float(np.clip(fz, -c.max_support, c.max_support))


def pull_force(
    p_hand, v_hand, p_grip, v_grip, stiffness: float, damping: float, max_force: float
) -> np.ndarray:
    """The arm's horizontal spring-damper force (3, z = 0), its magnitude limited."""
    f = np.zeros(3)
    f[:2] = stiffness * (np.asarray(p_hand)[:2] - np.asarray(p_grip)[:2]) + damping * (
        np.asarray(v_hand)[:2] - np.asarray(v_grip)[:2]
    )
    n = float(np.linalg.norm(f))
    if n > max_force:
        f *= max_force / n
    return f


class HumanPuller(LeafSystem):
    """Input `body_poses` (the station's `sim_body_poses`); outputs `spatial_forces` (on the
    object's body) and `hand` (6: hand target xyz, applied force xyz, W) for the logs."""

    def __init__(self, plant, body, config: HumanPull):
        super().__init__()
        self.set_name("human")
        problems = config.problems()
        if problems:
            raise ValueError(f"human.{problems[0][0]}: {problems[0][1]}")
        self._config = config
        self._body = body.index()
        self._p_BoQ = np.asarray(config.grip_point, float)
        self._dt = 1.0 / config.rate_hz
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", plant.get_body_poses_output_port().Allocate()
        )
        # [hand anchor (x, y; z = the grip's height at t = 0); previous p_grip (3); filtered force (3);
        #  hand target (3); spare; lifting together: phase (0 resting, 1 lifting/carrying,
        #  2 going along), t_lift, the body origin's height at t = 0, z*]
        self._state = self.DeclareDiscreteState(17)
        self._weight = body.default_mass() * 9.81
        self.DeclareInitializationDiscreteUpdateEvent(self._init)
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)
        self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc,
            prerequisites_of_calc={self.discrete_state_ticket(self._state)},
        )
        self.DeclareVectorOutputPort(
            "hand",
            6,
            lambda c, o: o.SetFromVector(self._x(c)[[9, 10, 11, 6, 7, 8]]),
            prerequisites_of_calc={self.discrete_state_ticket(self._state)},
        )

    def _x(self, context) -> np.ndarray:
        return context.get_discrete_state(self._state).get_value()

    def _grip(self, context) -> np.ndarray:
        X = self._poses.Eval(context)[int(self._body)]
        return X.multiply(self._p_BoQ)

    def _init(self, context, state):
        p = self._grip(context)
        x = np.zeros(17)
        x[0:3], x[3:6], x[12] = p, p, 1.0
        x[15] = self._poses.Eval(context)[int(self._body)].translation()[2]
        x[16] = p[2]
        x[9:12] = p + np.r_[hand_offset(self._config.path, context.get_time())[0], 0.0]
        state.get_mutable_vector(self._state).SetFromVector(x)

    def _update(self, context, state):
        c = self._config
        x = self._x(context).copy()
        p = self._grip(context)
        if not np.all(np.isfinite(p)):
            return
        v_grip = (p - x[3:6]) / self._dt
        t = context.get_time()
        offset, v_off = hand_offset(c.path, t)
        f = np.zeros(3)
        if c.path and t < c.path[0].t:  # not leading yet: the hand goes along with the object
            x[0:2] = p[:2] - np.asarray(c.path[0].xy, float)
        elif c.lift_height > 0 and x[13] == 2:  # after the path: the hand follows the box
            a = min(1.0, self._dt / c.follow_time_constant)
            x[0:2] += a * (p[:2] - (x[0:2] + offset))
            hand = np.r_[x[0:2] + offset, p[2]]
            f = pull_force(hand, np.zeros(3), p, v_grip, c.stiffness, c.damping, c.max_force)
        else:
            hand = np.r_[x[0:2] + offset, p[2]]
            f = pull_force(hand, np.r_[v_off, 0.0], p, v_grip, c.stiffness, c.damping, c.max_force)
        if c.lift_height > 0:
            f[2] = self._lift(x, p, v_grip[2], t, context)
        elif c.support_stiffness > 0:  # holding its end up at the height it had at the start
            fz = c.support_stiffness * (x[2] - p[2]) - c.support_damping * v_grip[2]
            f[2] = float(np.clip(fz, -c.max_support, c.max_support))
        a = 1.0 if c.time_constant <= 0 else min(1.0, self._dt / c.time_constant)
        x[6:9] = (1 - a) * x[6:9] + a * f
        x[3:6] = p
        x[9:12] = np.r_[x[0:2] + offset, x[16] if c.lift_height > 0 else x[2]]
        state.get_mutable_vector(self._state).SetFromVector(x)

    def _lift(self, x, p, vz: float, t: float, context) -> float:
        """F_z of lifting together (module docstring); updates the phase, t_lift and z* in x."""
        c = self._config
        if x[13] == 0:
            if self._poses.Eval(context)[int(self._body)].translation()[2] < x[15] + c.lift_trigger:
                return 0.0  # the box is on the table: the human holds nothing yet
            x[13], x[14] = 1, t
        if x[13] == 1:
            sigma = smoothstep((t - x[14]) / c.lift_duration)
            x[16] = x[2] + c.lift_height * sigma
            if c.path and t >= c.path[-1].t and sigma >= 1.0:
                x[13] = 2
            return lift_support(c, x[16], p[2], vz, sigma * c.share * self._weight)
        x[16] += min(1.0, self._dt / c.follow_time_constant) * (p[2] - x[16])
        w = float(np.clip((p[2] - x[2]) / c.lift_height, 0.0, 1.0))
        return lift_support(c, x[16], p[2], vz, w * c.share * self._weight)

    def _calc(self, context, out):
        f = self._x(context)[6:9]
        F = ExternallyAppliedSpatialForce()
        F.body_index = self._body
        F.p_BoBq_B = self._p_BoQ
        F.F_Bq_W = SpatialForce(np.zeros(3), f)
        out.set_value([F])
