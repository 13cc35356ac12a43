"""The locomotion planner's core (Sec. III): gait schedule -> footholds -> ZMP COM plan -> swing.

`LocomotionCore.step(t, terms, command)` advances the gait schedule, plans the footholds of
the legs about to swing on the whole-body COM (foothold QP), starts and re-targets the swing
trajectories, re-plans the COM over a receding horizon from the *measured* COM state (at a
fixed rate and at every support change; the support polygons are the stance feet now and the
planned footholds after touchdown), and returns the WBC's references for time t.
Per gait (`config.GaitParameters`): cycle time and duty factor, a full-support lead-in after
switching to it, the foothold feedback (gain; on the measured or the cycle-mean velocity) and
the swing feet's lift-off / touchdown speeds. With flight phases the COM height is planned free
and the torso height reference follows it. Every plan's ZMP is checked at its samples
(`diag.zmp_violations`). Early touchdown (`touchdown.py`): a swinging foot with contact evidence
from the measured state and the estimated foot force (`step`'s `foot_forces`) is reported to the
schedule, which puts it in stance at once; that is a support change, so the stance point is
measured and the footholds and the COM are re-planned (`diag.early_touchdowns`).
No Drake systems: the LeafSystem adapter is `alma/planning/system.py`.
"""

from __future__ import annotations

import collections
import dataclasses
import math

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from alma.common.so3 import yaw_from_matrix
from alma.control.references import Orientation, Trajectory3, WbcReferences
from alma.planning.append_log import copy_fields
from alma.planning.com_planner import ComPlanner
from alma.planning.config import Locomotion
from alma.planning.diagnostics import PlannerDiagnostics
from alma.planning.footholds import FootholdParams, arc_displacement, plan_footholds
from alma.planning.gait_schedule import GaitSchedule
from alma.planning.planner_params import (
    Command,
    Nominal,
    com_planner_params,
    configured_gaits,
    cross3,
    gait_parameters,
    rot2,
)
from alma.planning.swing import SwingTrajectory
from alma.planning.touchdown import TouchdownDetector
from alma.planning.zmp import planned_zmp_violations, with_margins

ZMP_TOL = 1e-3  # [m] a planned ZMP sample this far outside its margin-eroded polygon is a violation
REPLAN_DEFER_S = 0.01  # [s] a periodic COM re-plan this close before a support change waits for it


class LocomotionCore:
    """The planner's runtime (schedule, COM plan, footholds, swings), held in the
    `LocomotionPlanner`'s Context: `copy.deepcopy` (twice per update, every Context clone)
    shares what a tick never mutates (config, gaits, parameters, the nominal stance; the plan,
    swing splines, stance points and footholds, which it replaces), and the schedule, the
    diagnostics, the touchdown detector and `ComPlanner` copy only what they mutate (their
    `__deepcopy__`): a copy costs the same at every tick of a run."""

    # Never mutated by a tick (shared), containers of shared values (copied shallow), and the
    # parts with their own __deepcopy__; anything else is deep-copied (`copy_fields`).
    _SHARED = frozenset(
        {"config", "legs", "gait_params", "gaits", "foothold_params", "_commands"}
        | {"_history_span", "plan", "nominal"}
    )
    _SHALLOW = frozenset({"swings", "swing_start", "_com_history", "stance_points", "footholds"})
    _OWN_COPY = frozenset({"schedule", "diag", "touchdown", "com"})

    def __deepcopy__(self, memo):
        return copy_fields(self, self._SHARED, self._SHALLOW, self._OWN_COPY, memo)

    def __init__(self, config: Locomotion, legs: tuple[str, ...]):
        self.config = config
        self.legs = legs
        self.gait_params = gait_parameters(config, legs)
        self.gaits = configured_gaits(self.gait_params, legs)
        if config.gait not in self.gaits:
            raise ValueError(
                f"locomotion.gait: unknown gait {config.gait!r} (known: {', '.join(self.gaits)})"
            )
        for i, c in enumerate(config.commands):
            if c.gait and c.gait not in self.gaits:
                raise ValueError(f"locomotion.commands[{i}].gait: unknown gait {c.gait!r}")
        self.schedule: GaitSchedule | None = None
        self._commands = sorted(config.commands, key=lambda c: c.t)
        # Gaits with flight phases need the height free (ballistic flight); the others plan at
        # the nominal height, a linear problem solved exactly by one QP.
        flight = any(
            g.has_flight_phase()
            for g in self.gaits.values()
            if g.name == config.gait or any(c.gait == g.name for c in config.commands)
        )
        self.com = ComPlanner(com_planner_params(config, "free" if flight else "fixed"))
        self.foothold_params = FootholdParams(
            reach_half_extent=tuple(config.reach_half_extent),
            feedback_gain=config.foothold_feedback_gain,
            solver=config.solver,
        )
        self.nominal: Nominal | None = None
        self.plan = None
        self.swings: dict[str, SwingTrajectory] = {}
        self.swing_start: dict[str, float] = {}
        self.footholds: dict[str, np.ndarray] = {}
        self.stance_points: dict[str, np.ndarray] = {}
        self.yaw_des = 0.0
        self.xy_des = np.zeros(2)
        self.t_last = None
        self.t_last_com = -math.inf
        self.diag = PlannerDiagnostics()
        self.touchdown = TouchdownDetector(config.early_touchdown, legs)
        self._com_history: collections.deque = collections.deque()  # (t, COM x-y), one cycle back
        self._history_span = max(g.cycle_time for g in self.gaits.values())

    # ---- setup --------------------------------------------------------------------------
    def start(self, t: float, terms) -> None:
        R = terms.R_WB
        yaw = yaw_from_matrix(R)
        Rz = rot2(yaw)
        # The nominal stance around the base (the hip projections), base-yaw frame. Footholds
        # centre this stance on the whole-body COM (Sec. III-B: the arm shifts the COM).
        hips = {leg: Rz.T @ (terms.p_feet[leg][:2] - terms.p_WB[:2]) for leg in self.legs}
        X_WB = RigidTransform(RotationMatrix(R), terms.p_WB)
        ground = min(p[2] for p in terms.p_feet.values())  # height of the stance contact points
        self.nominal = Nominal(
            terms.p_com[2] - ground, terms.p_WB[2], hips, X_WB.inverse() @ terms.X_WG, yaw
        )
        self.ground = self.ground0 = ground
        self.schedule = GaitSchedule(self.gaits["stand"], t)
        if self.config.gait != "stand":
            self._request(self.config.gait)
        self.stance_points = {leg: terms.p_feet[leg].copy() for leg in self.legs}
        self.yaw_des = yaw
        self.t_last = t

    # ---- one tick -----------------------------------------------------------------------
    def command_at(self, t: float) -> Command:
        cmd = Command()
        for c in self._commands:
            if t >= c.t:
                cmd = Command(c.vx, c.vy, c.yaw_rate, c.gait or cmd.gait)
        return cmd

    def step(
        self, t: float, terms, command: Command, foot_forces: dict | None = None
    ) -> WbcReferences:
        """References for time t from the measured `terms`; `foot_forces` (leg -> (3,) estimated
        force of the environment on the foot, world frame; None: not measured) is contact
        evidence for the early touchdown detection, with the foot kinematics of `terms`."""
        if self.nominal is None:
            self.start(t, terms)
        dt = max(0.0, t - self.t_last)
        self.t_last = t
        self._com_history.append((t, terms.p_com[:2].copy()))
        while len(self._com_history) > 2 and t - self._com_history[1][0] >= self._history_span:
            self._com_history.popleft()
        if (
            command.gait
            and command.gait != self.schedule.gait.name
            and (
                self.schedule.pending_gait is None
                or self.schedule.pending_gait.name != command.gait
            )
        ):
            self._request(command.gait)
        was_stance = {leg: self.schedule.in_stance(leg) for leg in self.legs}
        self.schedule.advance_to(t)
        self.yaw_des += command.yaw_rate * dt
        touchdown = False
        stance_z = [
            terms.p_feet[leg][2]
            for leg in self.legs
            if self.schedule.in_stance(leg) and was_stance[leg]
        ]
        if stance_z:  # flat ground at the height of the stance contact points
            self.ground = min(stance_z)
        self._detect_touchdowns(t, terms, foot_forces)
        for leg in self.legs:
            now_stance = self.schedule.in_stance(leg)
            if not now_stance and leg not in self.swings:  # lift-off: a new swing
                self._start_swing(t, leg, terms, command)
            if not was_stance[leg] and now_stance:
                touchdown = True
                self.swings.pop(leg, None)
            if now_stance and leg not in self.swings:
                self.stance_points[leg] = terms.p_feet[leg].copy()
        # Re-plan at every support change and at the fixed rate -- but not just before a support
        # change: the COM planner merges a first phase shorter than its min_phase_duration into
        # the next one, so a plan started a few ms before a lift-off would have to satisfy the
        # coming (smaller) polygon already at the measured state, and is infeasible. Such a
        # re-plan is deferred to the change itself.
        changed = any(was_stance[leg] != self.schedule.in_stance(leg) for leg in self.legs)
        due = (t - self.t_last_com) >= 1.0 / self.config.com_replan_hz
        if (
            due
            and not changed
            and self.plan is not None
            and self.schedule.upcoming_events(REPLAN_DEFER_S)
        ):
            due = False
        replan = touchdown or changed or due or self.plan is None
        if replan:
            self._plan_footholds(t, terms, command)
            self._plan_com(t, terms, command)
        return self._references(t, terms, command)

    def _detect_touchdowns(self, t: float, terms, foot_forces) -> None:
        """Early touchdown: a swinging foot with contact evidence is put in stance now (the loop in
        `step` then treats it as a touchdown: stance point measured, re-plan)."""
        for leg in self.legs:
            if self.schedule.in_stance(leg) or leg not in self.swings:
                self.touchdown.reset(leg)
                continue
            sw = self.swings[leg]
            fz = None if foot_forces is None else float(foot_forces[leg][2])
            i = self.legs.index(leg)
            z, vz = float(terms.p_feet_all[i, 2]), float(terms.v_feet_all[3 * i + 2])
            p_ref, v_ref, _ = sw.evaluate(t)
            ev = self.touchdown.check(
                t,
                leg,
                sw.phase(t),
                sw.t_touchdown - t,
                z - self.ground,
                z - float(p_ref[2]),
                vz - float(v_ref[2]),
                fz,
                terms.p_feet_all[i],
            )
            if ev is not None and self.schedule.report_touchdown(leg):
                self.diag.early_touchdowns.append(ev)

    def _request(self, name: str) -> None:
        """Ask the schedule for gait `name` (switch at its next safe instant, then the lead-in)."""
        self.schedule.request_gait(self.gaits[name], lead_in=self.gait_params[name].lead_in)

    def _foothold_params(self, gait_name: str) -> FootholdParams:
        gain = self.gait_params[gait_name].foothold_feedback_gain
        if gain == self.foothold_params.feedback_gain:
            return self.foothold_params
        return dataclasses.replace(self.foothold_params, feedback_gain=gain)

    def _feedback_velocity(self, gait, terms) -> np.ndarray:
        """The COM velocity the foothold feedback acts on: measured, or (`feedback_on_cycle_mean`)
        the mean over the last cycle of `gait` (over the history there is, at the start)."""
        if not self.gait_params[gait.name].feedback_on_cycle_mean:
            return terms.v_com[:2]
        t_now, p_now = self._com_history[-1]
        t_from = t_now - gait.cycle_time
        t0, p0 = self._com_history[0]
        for tk, pk in self._com_history:
            if tk > t_from:
                break
            t0, p0 = tk, pk
        if t_now - t0 < 0.1:
            return np.zeros(2)  # no history yet: no feedback
        return (p_now - p0) / (t_now - t0)

    def _v_des_world(self, command: Command) -> np.ndarray:
        return rot2(self.yaw_des) @ np.array([command.vx, command.vy])

    def _start_swing(self, t: float, leg: str, terms, command: Command) -> None:
        swing = self.schedule.next_swing(leg)
        t0, t1 = swing if swing is not None else (t, t + 0.3)
        target = self.footholds.get(leg)
        if target is None:
            target = terms.p_feet[leg][:2]
        # Flat ground: the target contact point (foot sphere centre) is at the stance height.
        gp = self.gait_params[self.schedule.gait.name]
        self.swings[leg] = SwingTrajectory(
            terms.p_feet[leg],
            np.array([target[0], target[1]]),
            t0,
            t1 - t0,
            self.config.swing_apex_height,
            ground_height=self.ground,
            liftoff_speed=gp.swing_liftoff_speed,
            touchdown_speed=gp.swing_touchdown_speed,
        )

    def _plan_footholds(self, t: float, terms, command: Command) -> None:
        """Footholds of the legs swinging or about to swing, on the whole-body COM predicted
        at each leg's touchdown by the current COM plan (the measured motion, not the command:
        the foothold planner's own prediction assumes the commanded velocity)."""
        legs = [
            leg
            for leg in self.legs
            if not self.schedule.in_stance(leg)
            or self.schedule.time_to_liftoff(leg) < self.schedule.gait.cycle_time
        ]
        legs = [leg for leg in legs if math.isfinite(self.schedule.time_to_touchdown(leg))]
        if not legs:
            return
        gait = self.schedule.pending_gait or self.schedule.gait
        v_cmd = np.array([command.vx, command.vy])
        for leg in legs:
            t_td = self.schedule.time_to_touchdown(leg)
            if self.plan is not None:
                p_td = np.asarray(self.plan.position(t + t_td), float)[:2]
            else:
                p_td = terms.p_com[:2] + terms.v_com[:2] * t_td
            com_arg = p_td - arc_displacement(v_cmd, self.yaw_des, command.yaw_rate, t_td)
            plan = plan_footholds(
                [leg],
                {leg: self.nominal.hip_offsets_B[leg]},
                com_arg,
                self._feedback_velocity(gait, terms),
                self.nominal.com_height,
                self.yaw_des,
                v_cmd,
                command.yaw_rate,
                {leg: t_td},
                {leg: max(gait.duty(leg) * gait.cycle_time, 1e-3)},
                {leg: self.footholds[leg]} if leg in self.footholds else None,
                self._foothold_params(gait.name),
            )
            if not plan.ok:
                self.diag.foothold_failures += 1
            p = np.asarray(plan.footholds[leg], float)
            self.footholds[leg] = p
            if leg in self.swings:
                self.swings[leg] = self.swings[leg].retarget(
                    t,
                    np.array([p[0], p[1]]),
                    min_remaining=self.config.swing_retarget_min_remaining,
                )
        self.diag.footholds = dict(self.footholds)

    def _plan_com(self, t: float, terms, command: Command) -> None:
        phases = []
        horizon = self.config.com_horizon
        events = self.schedule.upcoming_events(horizon)
        touchdowns = {
            leg: [e.time for e in events if e.leg == leg and e.kind == "touchdown"]
            for leg in self.legs
        }
        liftoffs = {
            leg: [e.time for e in events if e.leg == leg and e.kind == "liftoff"]
            for leg in self.legs
        }
        v_w = self._v_des_world(command)
        for ph in self.schedule.support_phases(horizon):
            pts = [
                self._contact_point(leg, ph.t_start, t, touchdowns[leg], liftoffs[leg], v_w, terms)
                for leg in ph.stance_legs
            ]
            phases.append((ph.t_start, ph.t_end, np.array(pts) if pts else None))
        a0 = self.plan.acceleration(t) if self.plan is not None else np.zeros(3)
        v = self._v_des_world(command)
        plan = self.com.solve(
            t,
            terms.p_com,
            terms.v_com,
            a0,
            with_margins(phases, self.config.zmp_margin),
            v,
            self.nominal.com_height + self.ground,
            ground_height=self.ground,
        )
        self.diag.com_solves += 1
        self._check_zmp(t, plan)
        self.diag.last_com_solve_s = plan.solve_time
        self.diag.com_solve_times.append(plan.solve_time)
        if not plan.ok:
            self.diag.com_failures += 1
        elif not plan.feasible:
            self.diag.com_infeasible += 1
        self.plan = plan
        self.t_last_com = t
        self.diag.polygons = phases

    def _torso_height(self, p, v, a) -> np.ndarray:
        """Torso height reference (z, z', z''). With the height fixed, the nominal base height; with
        it free (flight gaits), the planned COM's vertical motion carried over to the base (the
        nominal COM-to-base height offset kept): the WBC tracks the base height, not the COM's, so
        without this the planned push-off and ballistic flight would never be executed."""
        if self.com.params.height_mode != "free":
            return np.array([self.nominal.base_height, 0.0, 0.0])
        offset = self.nominal.com_height + self.ground0 - self.nominal.base_height
        return np.array([float(p[2]) - offset, float(v[2]), float(a[2])])

    def _check_zmp(self, t: float, plan) -> None:
        """Evaluate the plan's ZMP at its constraint samples after t (not the solver's own claim)."""
        if not plan.ok:
            return
        v = planned_zmp_violations(plan, t, self.ground)
        self.diag.zmp_samples += int(v.size)
        if v.size:
            self.diag.zmp_violations += int(np.count_nonzero(v > ZMP_TOL))
            self.diag.zmp_max_violation_m = max(self.diag.zmp_max_violation_m, float(v.max()))

    def _contact_point(self, leg, t_phase, t, touchdowns, liftoffs, v_w, terms) -> np.ndarray:
        """Where `leg` stands during a phase starting at t_phase: its stance point until it
        lifts off; after its k-th upcoming touchdown, the planned foothold (k = 0) advanced by
        the commanded velocity for later steps."""
        in_stance_now = self.schedule.in_stance(leg)
        lifted = [x for x in liftoffs if x <= t_phase + 1e-9]
        landed = [x for x in touchdowns if x <= t_phase + 1e-9]
        if in_stance_now and not lifted:
            return self.stance_points[leg][:2]
        if not landed:  # in the air during this phase? (should not be asked) — use the target
            landed = touchdowns[:1] or [t]
        t0 = touchdowns[0] if touchdowns else t
        base = self.footholds.get(leg)
        if base is None:
            base = terms.p_feet[leg][:2] + v_w * (t0 - t)
        return np.asarray(base, float) + v_w * (landed[-1] - t0)

    def _references(self, t: float, terms, command: Command) -> WbcReferences:
        p, v, a = self.plan.evaluate(t)
        contact = np.array([self.schedule.in_stance(leg) for leg in self.legs] + [False])
        feet = []
        for leg in self.legs:
            if leg in self.swings and not contact[self.legs.index(leg)]:
                feet.append(
                    Trajectory3(*[np.asarray(x, float) for x in self.swings[leg].evaluate(t)])
                )
            else:
                feet.append(Trajectory3(self.stance_points[leg].copy()))
        q = RollPitchYaw(0.0, 0.0, self.yaw_des).ToQuaternion()
        torso = Orientation(
            np.array([q.w(), q.x(), q.y(), q.z()]), np.array([0.0, 0.0, command.yaw_rate])
        )
        # The gripper is carried: its initial pose held in the measured base frame.
        X_WB = RigidTransform(RotationMatrix(terms.R_WB), terms.p_WB)
        X_WG = X_WB @ self.nominal.X_BG
        qg = X_WG.rotation().ToQuaternion()
        w_B, v_B = terms.u[:3], terms.u[3:6]
        r = X_WG.translation() - terms.p_WB
        return WbcReferences(
            contact=contact,
            com=Trajectory3(np.asarray(p, float), np.asarray(v, float), np.asarray(a, float)),
            height=self._torso_height(p, v, a),
            torso=torso,
            feet=feet,
            gripper_p=Trajectory3(X_WG.translation(), v_B + cross3(w_B, r)),
            gripper_R=Orientation(np.array([qg.w(), qg.x(), qg.y(), qg.z()]), w_B.copy()),
            gripper_wrench=np.zeros(6),
            gripper_mode=0,
        )
