"""Grasps in the simulator (sim only): a weld constraint gripper ↔ object that engages when the
gripper reaches the object's grasp frame, and releases (the object slips out) when the force it
transmits exceeds the grip's strength.

The station adds one weld constraint per `grasp: true` scene object (`alma/station/sim.py`) and
lists it as a `GraspSpec`; `GraspMonitor` is the Simulator monitor (`Simulator.set_monitor`,
installed by `alma.run`) that switches them, after every step, through
`MultibodyPlant.SetConstraintActiveStatus` — the only way to change a constraint at run time.

Force transmitted by the weld: from the object's own dynamics, f_grip = m (a_Bcm − g) − f_applied
(the object's other external forces are the applied ones — a human's pull — and, for a free
object, none else while grasped), with a_Bcm the centre-of-mass acceleration of the plant's last
step (`get_generalized_acceleration_output_port` of the object's instance). It is low-passed
(`time_constant`) before the comparison, as a grip does not slip on a 1 ms spike.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import EventStatus


@dataclass
class GraspSpec:
    name: str  # the scene object's
    constraint: object  # MultibodyConstraintId
    gripper_frame: object  # Frame G
    object_frame: object  # the frame G is welded onto
    object_body: object  # RigidBody (the grasped one)
    instance: object  # ModelInstanceIndex of the object
    engage_distance: float = 0.0  # > 0: starts released, engages within this distance (m)
    engage_angle: float = 0.1  # rad: ... and within this angle
    force_limit: float = 0.0  # > 0: releases beyond this transmitted force (N)
    free_body: bool = False  # the object is a free body (its dynamics give the grip force)


@dataclass
class GraspEvents:
    engaged_at: float | None = None  # s
    released_at: float | None = None
    max_force: float = 0.0  # N, filtered grip force, peak while engaged
    log: list = field(default_factory=list)  # (t, "engaged" | "released", detail)


class GraspMonitor:
    """Call with the root context after each step; `events[name]` records what happened."""

    def __init__(self, plant, specs: list[GraspSpec], time_constant: float = 0.02):
        self._plant = plant
        self.specs = list(specs)
        self.events = {s.name: GraspEvents() for s in self.specs}
        self._tc = time_constant
        self._force = {s.name: np.zeros(3) for s in self.specs}
        self._t_last = {s.name: None for s in self.specs}
        self._simulator = None
        self._started = False
        self._g = plant.gravity_field().gravity_vector()

    def attach(self, simulator) -> None:
        """Installs this monitor on `simulator` (before `Initialize`)."""
        self._simulator = simulator
        simulator.set_monitor(self)

    def __call__(self, root_context):
        if self._simulator is None:
            return EventStatus.DidNothing()
        if not self._started:  # end of Initialize(), before the first step
            self._started = True
            for s in self.specs:
                if s.engage_distance > 0:
                    self._set(s, False)
        ctx = self._plant.GetMyContextFromRoot(root_context)
        t = root_context.get_time()
        for s in self.specs:
            active = self._plant.GetConstraintActiveStatus(ctx, s.constraint)
            ev = self.events[s.name]
            if ev.engaged_at is None and s.engage_distance <= 0 and active:
                ev.engaged_at = t
            if not active and ev.engaged_at is None and ev.released_at is None:
                if s.engage_distance > 0 and self._at_handle(ctx, s):
                    self._set(s, True)
                    ev.engaged_at = t
                    ev.log.append((t, "engaged", ""))
                continue
            if active and ev.engaged_at is not None and s.force_limit > 0 and s.free_body:
                f = self._grip_force(ctx, s, t)
                n = float(np.linalg.norm(f))
                ev.max_force = max(ev.max_force, n)
                if n > s.force_limit:
                    self._set(s, False)
                    ev.released_at = t
                    ev.log.append((t, "released", f"grip force {n:.1f} N > {s.force_limit:g} N"))
        return EventStatus.Succeeded()

    def _set(self, s: GraspSpec, active: bool) -> None:
        ctx = self._plant.GetMyMutableContextFromRoot(self._simulator.get_mutable_context())
        self._plant.SetConstraintActiveStatus(ctx, s.constraint, active)

    def _at_handle(self, ctx, s: GraspSpec) -> bool:
        X = s.gripper_frame.CalcPose(ctx, s.object_frame)
        angle = abs(X.rotation().ToAngleAxis().angle())
        return float(np.linalg.norm(X.translation())) <= s.engage_distance and angle <= s.engage_angle

    def _grip_force(self, ctx, s: GraspSpec, t: float) -> np.ndarray:
        """The force the gripper exerts on the object (W), low-passed."""
        plant, body = self._plant, s.object_body
        vdot = plant.get_generalized_acceleration_output_port(s.instance).Eval(ctx)
        v = plant.GetVelocities(ctx, s.instance)
        X_WB = body.EvalPoseInWorld(ctx)
        w, alpha, a_o = v[0:3], vdot[0:3], vdot[3:6]  # free body: [ω; v_Bo] in W and its derivative
        p_com = X_WB.rotation().multiply(body.CalcCenterOfMassInBodyFrame(ctx))
        a_com = a_o + np.cross(alpha, p_com) + np.cross(w, np.cross(w, p_com))
        applied = np.zeros(3)
        port = plant.get_applied_spatial_force_input_port()
        if port.HasValue(ctx):
            for F in port.Eval(ctx):
                if F.body_index == body.index():
                    applied += F.F_Bq_W.translational()
        f = body.get_mass(ctx) * (a_com - self._g) - applied
        last = self._t_last[s.name]
        dt = 0.0 if last is None else max(0.0, t - last)
        self._t_last[s.name] = t
        a = 1.0 if self._tc <= 0 or last is None else min(1.0, dt / self._tc)
        self._force[s.name] = (1 - a) * self._force[s.name] + a * f
        return self._force[s.name]
