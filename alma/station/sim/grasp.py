"""Grasps in the simulator (sim only): a weld constraint gripper ↔ object that engages when the
gripper reaches the object's grasp frame, and releases (the object slips out) when the force it
transmits exceeds the grip's strength.

The station adds one weld constraint per `grasp: true` scene object (`alma/station/sim/station.py`) and
lists it as a `GraspSpec`; `GraspMonitor` is the Simulator monitor (`Simulator.set_monitor`,
installed by `alma.run`) that switches them, after every step, through
`MultibodyPlant.SetConstraintActiveStatus` — the only way to change a constraint at run time.

Closing on a handle (`engage_distance` > 0) is not a snap: a weld switched on with the gripper
a few mm and degrees off pulls it there within one time step (joint speeds of tens of rad/s at
the light wrist). The closing gripper is a compliant capture instead: within `engage_distance` /
`engage_angle` a spring-damper G ↔ grasp frame (`grasp_capture.GraspCapture`, its scale a
context parameter) stiffens over `CAPTURE.ramp_s` and pulls G onto the frame; the weld takes
over once the residual is below `CAPTURE.weld_distance` / `weld_angle` (or after
`CAPTURE.timeout_s`, if still within the capture region), and the spring goes slack again. A
handle that gets away (twice the capture region, or the timeout outside it) is let go: the
spring goes slack and a later reach captures it afresh.

The gripper opens on the station's `gripper_command` input (`ports.GRIPPER_COMMAND`, the same
port the LCM station sends as `joint_command_t.gripper`): 1 = open, 0 = closed (unconnected: closed,
as before the port existed). Opening releases the weld and slackens a capture (`opened_at`; not a
drop); an open gripper engages nothing; closing it again lets a released grasp capture afresh.

Force transmitted by the weld: from the object's own dynamics, f_grip = m (a_Bcm − g) − f_applied
− f_contact (the object's other external forces: the applied ones — a human's pull — and its
point contacts, e.g. the table a box rests on), with a_Bcm the centre-of-mass acceleration of the plant's last
step (`get_generalized_acceleration_output_port` of the object's instance). It is low-passed
(`time_constant`) before the comparison, as a grip does not slip on a 1 ms spike; the first
`WELD_SETTLE_S` after a weld engages are not compared (the weld closing the capture's residual).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from alma.station.ports import GRIPPER_OPEN

# s after a weld engages on a captured object before its grip force counts: the weld pulls the
# capture's last millimetre in within a step or two (a spike of kN on a light box), not a load
WELD_SETTLE_S = 0.1


@dataclass(frozen=True)
class Capture:
    """The closing gripper's pull (a spring-damper of these constants, ramped in)."""

    force_stiffness: float = 10000.0  # N/m
    force_damping: float = 150.0  # N·s/m
    torque_stiffness: float = 200.0  # N·m/rad
    torque_damping: float = 0.6  # N·m·s/rad (the wrist is light: ~6e-4 kg·m² about its axis)
    ramp_s: float = 0.2
    weld_distance: float = 0.0015  # m
    weld_angle: float = 0.01  # rad
    timeout_s: float = 0.6  # weld whatever is left after this long


CAPTURE = Capture()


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
    capture: object = None  # (GraspCapture, index): the closing gripper's pull G ↔ object frame


@dataclass
class GraspEvents:
    engaged_at: float | None = None  # s
    released_at: float | None = None
    max_force: float = 0.0  # N, filtered grip force, peak while engaged
    opened_at: float | None = None  # s: the gripper opened (commanded) while engaged
    log: list = field(default_factory=list)  # (t, "engaged" | "released", detail)


class GripperCommandInput(LeafSystem):
    """The station's `gripper_command` (1: 0 closed, 1 open), read by the `GraspMonitor`."""

    def __init__(self):
        super().__init__()
        self.set_name("gripper_command")
        self._in = self.DeclareVectorInputPort("gripper_command", 1)

    def is_open(self, root_context) -> bool:
        """Open iff connected and the command rounds to `GRIPPER_OPEN` (non-finite: closed)."""
        context = self.GetMyContextFromRoot(root_context)
        if not self._in.HasValue(context):
            return False
        u = float(self._in.Eval(context)[0])
        return bool(np.isfinite(u) and round(u) == GRIPPER_OPEN)


class GraspMonitor:
    """Call with the root context after each step; `events[name]` records what happened.
    `command`: the station's `GripperCommandInput` (None: the gripper never opens)."""

    def __init__(self, plant, specs: list[GraspSpec], time_constant: float = 0.02, command=None):
        self._plant = plant
        self._command = command
        self._was_open = False
        self.specs = list(specs)
        self.events = {s.name: GraspEvents() for s in self.specs}
        self._tc = time_constant
        self._force = {s.name: np.zeros(3) for s in self.specs}
        self._t_last = {s.name: None for s in self.specs}
        self._capturing = {s.name: None for s in self.specs}  # when the capture started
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
        opened = self._command is not None and self._command.is_open(root_context)
        closing = self._was_open and not opened
        self._was_open = opened
        for s in self.specs:
            active = self._plant.GetConstraintActiveStatus(ctx, s.constraint)
            ev = self.events[s.name]
            if opened:
                self._open(s, ev, t, active)
                continue
            if closing and ev.opened_at is not None and s.engage_distance > 0:
                ev.engaged_at = None  # closed again after a commanded release: may grasp afresh
            if ev.engaged_at is None and s.engage_distance <= 0 and active:
                ev.engaged_at = t
            if not active and ev.engaged_at is None and ev.released_at is None:
                if s.engage_distance > 0:
                    self._close(ctx, s, ev, t)
                continue
            settled = ev.engaged_at is not None and (
                s.engage_distance <= 0 or t - ev.engaged_at >= WELD_SETTLE_S
            )
            if active and settled and s.force_limit > 0 and s.free_body:
                f = self._grip_force(ctx, s, t)
                n = float(np.linalg.norm(f))
                ev.max_force = max(ev.max_force, n)
                if n > s.force_limit:
                    self._set(s, False)
                    ev.released_at = t
                    ev.log.append((t, "released", f"grip force {n:.1f} N > {s.force_limit:g} N"))
        return EventStatus.Succeeded()

    def _open(self, s: GraspSpec, ev: GraspEvents, t: float, active: bool) -> None:
        """The gripper is commanded open: release the weld, slacken a capture."""
        if active:
            self._set(s, False)
            ev.opened_at = t
            ev.log.append((t, "opened", "gripper commanded open"))
        if self._capturing[s.name] is not None:
            self._pull(s, 0.0)
            self._capturing[s.name] = None
            ev.log.append((t, "capture lost", "gripper commanded open"))

    def _set(self, s: GraspSpec, active: bool) -> None:
        ctx = self._plant.GetMyMutableContextFromRoot(self._simulator.get_mutable_context())
        self._plant.SetConstraintActiveStatus(ctx, s.constraint, active)

    def _offset(self, ctx, s: GraspSpec) -> tuple[float, float]:
        """|p| (m) and angle (rad) of G in the object's grasp frame."""
        X = s.gripper_frame.CalcPose(ctx, s.object_frame)
        return float(np.linalg.norm(X.translation())), abs(X.rotation().ToAngleAxis().angle())

    def _close(self, ctx, s: GraspSpec, ev: GraspEvents, t: float) -> None:
        """Released, engaging on reach: capture (if the spec has a capture spring), then weld."""
        d, a = self._offset(ctx, s)
        t0 = self._capturing[s.name]
        if t0 is None:
            if d > s.engage_distance or a > s.engage_angle:
                return
            if s.capture is None:
                self._weld(s, ev, t, f"at {d * 1e3:.1f} mm, {a:.3f} rad")
                return
            self._capturing[s.name] = t0 = t
            ev.log.append((t, "capturing", f"at {d * 1e3:.1f} mm, {a:.3f} rad"))
        c = CAPTURE
        ramp = 1.0 if c.ramp_s <= 0 else min(1.0, (t - t0) / c.ramp_s)
        inside = d <= s.engage_distance and a <= s.engage_angle
        if (ramp >= 1.0 and d <= c.weld_distance and a <= c.weld_angle) or (
            t - t0 >= c.timeout_s and inside
        ):
            self._pull(s, 0.0)
            self._weld(
                s, ev, t, f"after {t - t0:.3f} s of capture, at {d * 1e3:.2f} mm, {a:.4f} rad"
            )
        elif t - t0 >= c.timeout_s or d > 2 * s.engage_distance or a > 2 * s.engage_angle:
            self._pull(s, 0.0)  # the handle got away from the closing gripper: open again
            self._capturing[s.name] = None
            ev.log.append((t, "capture lost", f"at {d * 1e3:.1f} mm, {a:.3f} rad"))
        else:
            self._pull(s, ramp)

    def _weld(self, s: GraspSpec, ev: GraspEvents, t: float, detail: str) -> None:
        self._set(s, True)
        ev.engaged_at = t
        ev.log.append((t, "engaged", detail))

    def _pull(self, s: GraspSpec, scale: float) -> None:
        """The capture's spring-damper at `scale` of `CAPTURE`'s constants (0: slack)."""
        system, k = s.capture
        system.set_scale(
            system.GetMyMutableContextFromRoot(self._simulator.get_mutable_context()), k, scale
        )

    def _contact_force(self, ctx, body) -> np.ndarray:
        """The point contacts' force on `body` (W): a box resting on a table is not gripped."""
        f = np.zeros(3)
        results = self._plant.get_contact_results_output_port().Eval(ctx)
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            if info.bodyB_index() == body.index():
                f += info.contact_force()
            elif info.bodyA_index() == body.index():
                f -= info.contact_force()
        return f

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
        f = body.get_mass(ctx) * (a_com - self._g) - applied - self._contact_force(ctx, body)
        last = self._t_last[s.name]
        dt = 0.0 if last is None else max(0.0, t - last)
        self._t_last[s.name] = t
        a = 1.0 if self._tc <= 0 or last is None else min(1.0, dt / self._tc)
        self._force[s.name] = (1 - a) * self._force[s.name] + a * f
        return self._force[s.name]
