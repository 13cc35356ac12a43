"""The locomotion planner's core (Sec. III): gait schedule -> footholds -> ZMP COM plan -> swing.

`LocomotionCore.step(t, terms, command)` advances the gait schedule, plans the footholds of
the legs about to swing on the whole-body COM (foothold QP), starts and re-targets the swing
trajectories, re-plans the COM over a receding horizon from the *measured* COM state (at a
fixed rate and at every touchdown; the support polygons are the stance feet now and the
planned footholds after touchdown), and returns the WBC's references for time t.
No Drake systems: the LeafSystem adapter is `alma/planning/system.py`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from alma.control.references import Orientation, Trajectory3, WbcReferences
from alma.planning.com_planner import ComPlanner, ComPlannerParams
from alma.planning.config import Locomotion
from alma.planning.footholds import FootholdParams, arc_displacement, plan_footholds
from alma.planning.gait import standard_gaits
from alma.planning.gait_schedule import GaitSchedule
from alma.planning.swing import SwingTrajectory


@dataclass
class Command:
    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0
    gait: str = ""


@dataclass
class Nominal:
    """Captured at the first step: what the planner holds and references against."""

    com_height: float  # whole-body COM above the ground
    base_height: float
    hip_offsets_B: dict  # leg -> (x, y) of the nominal stance foot from the base, base-yaw frame
    X_BG: object  # gripper pose in the base frame
    yaw: float


@dataclass
class PlannerDiagnostics:
    com_solves: int = 0
    com_failures: int = 0
    com_infeasible: int = 0
    foothold_failures: int = 0
    last_com_solve_s: float = 0.0
    footholds: dict = field(default_factory=dict)  # leg -> (2,) planned
    polygons: list = field(default_factory=list)  # upcoming support polygons (phases)
    com_solve_times: list = field(default_factory=list)

    def summary(self) -> dict:
        times = np.asarray(self.com_solve_times) * 1e3
        return {
            "com_plan_solves": self.com_solves,
            "com_plan_failures": self.com_failures,
            "com_plan_infeasible": self.com_infeasible,
            "foothold_failures": self.foothold_failures,
            "com_plan_solve_ms_median": float(np.median(times)) if times.size else 0.0,
        }


class LocomotionCore:
    def __init__(self, config: Locomotion, legs: tuple[str, ...]):
        self.config = config
        self.legs = legs
        self.gaits = standard_gaits(legs)
        if config.gait not in self.gaits:
            raise ValueError(f"locomotion.gait: unknown gait {config.gait!r} (known: {', '.join(self.gaits)})")
        for i, c in enumerate(config.commands):
            if c.gait and c.gait not in self.gaits:
                raise ValueError(f"locomotion.commands[{i}].gait: unknown gait {c.gait!r}")
        self.schedule: GaitSchedule | None = None
        self._commands = sorted(config.commands, key=lambda c: c.t)
        # Gaits with flight phases need the height free (ballistic flight); the others plan at
        # the nominal height, a linear problem solved exactly by one QP.
        flight = any(g.has_flight_phase() for g in self.gaits.values()
                     if g.name == config.gait or any(c.gait == g.name for c in config.commands))
        self.com = ComPlanner(ComPlannerParams(horizon=config.com_horizon, zmp_margin=config.zmp_margin,
                                               w_vel=config.com_velocity_weight, w_centroid=0.0,
                                               height_mode="free" if flight else "fixed", solver=config.solver))
        self.foothold_params = FootholdParams(reach_half_extent=tuple(config.reach_half_extent),
                                              feedback_gain=config.foothold_feedback_gain, solver=config.solver)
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

    # ---- setup --------------------------------------------------------------------------
    def start(self, t: float, terms) -> None:
        R = terms.R_WB
        yaw = math.atan2(R[1, 0], R[0, 0])
        Rz = _rot2(yaw)
        # The nominal stance around the base (the hip projections), base-yaw frame. Footholds
        # centre this stance on the whole-body COM (Sec. III-B: the arm shifts the COM).
        hips = {leg: Rz.T @ (terms.p_feet[leg][:2] - terms.p_WB[:2]) for leg in self.legs}
        X_WB = RigidTransform(RotationMatrix(R), terms.p_WB)
        ground = min(p[2] for p in terms.p_feet.values())  # height of the stance contact points
        self.nominal = Nominal(terms.p_com[2] - ground, terms.p_WB[2], hips, X_WB.inverse() @ terms.X_WG, yaw)
        self.ground = ground
        self.schedule = GaitSchedule(self.gaits["stand"], t)
        if self.config.gait != "stand":
            self.schedule.request_gait(self.gaits[self.config.gait])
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

    def step(self, t: float, terms, command: Command) -> WbcReferences:
        if self.nominal is None:
            self.start(t, terms)
        dt = max(0.0, t - self.t_last)
        self.t_last = t
        if command.gait and command.gait != self.schedule.gait.name and (
                self.schedule.pending_gait is None or self.schedule.pending_gait.name != command.gait):
            self.schedule.request_gait(self.gaits[command.gait])
        was_stance = {leg: self.schedule.in_stance(leg) for leg in self.legs}
        self.schedule.advance_to(t)
        self.yaw_des += command.yaw_rate * dt
        touchdown = False
        stance_z = [terms.p_feet[leg][2] for leg in self.legs if self.schedule.in_stance(leg) and was_stance[leg]]
        if stance_z:  # flat ground at the height of the stance contact points
            self.ground = min(stance_z)
        for leg in self.legs:
            now_stance = self.schedule.in_stance(leg)
            if not now_stance and leg not in self.swings:  # lift-off: a new swing
                self._start_swing(t, leg, terms, command)
            if not was_stance[leg] and now_stance:
                touchdown = True
                self.swings.pop(leg, None)
            if now_stance and leg not in self.swings:
                self.stance_points[leg] = terms.p_feet[leg].copy()
        replan = touchdown or (t - self.t_last_com) >= 1.0 / self.config.com_replan_hz or self.plan is None
        if replan:
            self._plan_footholds(t, terms, command)
            self._plan_com(t, terms, command)
        return self._references(t, terms, command)

    def _v_des_world(self, command: Command) -> np.ndarray:
        return _rot2(self.yaw_des) @ np.array([command.vx, command.vy])

    def _start_swing(self, t: float, leg: str, terms, command: Command) -> None:
        swing = self.schedule.next_swing(leg)
        t0, t1 = swing if swing is not None else (t, t + 0.3)
        target = self.footholds.get(leg)
        if target is None:
            target = terms.p_feet[leg][:2]
        # Flat ground: the target contact point (foot sphere centre) is at the stance height.
        self.swings[leg] = SwingTrajectory(terms.p_feet[leg], np.array([target[0], target[1]]), t0, t1 - t0,
                                           self.config.swing_apex_height, ground_height=self.ground)

    def _plan_footholds(self, t: float, terms, command: Command) -> None:
        """Footholds of the legs swinging or about to swing, on the whole-body COM predicted
        at each leg's touchdown by the current COM plan (the measured motion, not the command:
        the foothold planner's own prediction assumes the commanded velocity)."""
        legs = [leg for leg in self.legs if not self.schedule.in_stance(leg)
                or self.schedule.time_to_liftoff(leg) < self.schedule.gait.cycle_time]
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
                [leg], {leg: self.nominal.hip_offsets_B[leg]}, com_arg, terms.v_com[:2],
                self.nominal.com_height, self.yaw_des, v_cmd, command.yaw_rate, {leg: t_td},
                {leg: max(gait.duty(leg) * gait.cycle_time, 1e-3)},
                {leg: self.footholds[leg]} if leg in self.footholds else None, self.foothold_params,
            )
            if not plan.ok:
                self.diag.foothold_failures += 1
            p = np.asarray(plan.footholds[leg], float)
            self.footholds[leg] = p
            if leg in self.swings:
                self.swings[leg] = self.swings[leg].retarget(
                    t, np.array([p[0], p[1]]), min_remaining=self.config.swing_retarget_min_remaining)
        self.diag.footholds = dict(self.footholds)

    def _plan_com(self, t: float, terms, command: Command) -> None:
        phases = []
        horizon = self.config.com_horizon
        events = self.schedule.upcoming_events(horizon)
        touchdowns = {leg: [e.time for e in events if e.leg == leg and e.kind == "touchdown"] for leg in self.legs}
        liftoffs = {leg: [e.time for e in events if e.leg == leg and e.kind == "liftoff"] for leg in self.legs}
        v_w = self._v_des_world(command)
        for ph in self.schedule.support_phases(horizon):
            pts = [self._contact_point(leg, ph.t_start, t, touchdowns[leg], liftoffs[leg], v_w, terms)
                   for leg in ph.stance_legs]
            phases.append((ph.t_start, ph.t_end, np.array(pts) if pts else None))
        a0 = self.plan.acceleration(t) if self.plan is not None else np.zeros(3)
        v = self._v_des_world(command)
        plan = self.com.solve(t, terms.p_com, terms.v_com, a0, phases, v,
                              self.nominal.com_height + self.ground, ground_height=self.ground)
        self.diag.com_solves += 1
        self.diag.last_com_solve_s = plan.solve_time
        self.diag.com_solve_times.append(plan.solve_time)
        if not plan.ok:
            self.diag.com_failures += 1
        elif not plan.feasible:
            self.diag.com_infeasible += 1
        self.plan = plan
        self.t_last_com = t
        self.diag.polygons = phases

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
                feet.append(Trajectory3(*[np.asarray(x, float) for x in self.swings[leg].evaluate(t)]))
            else:
                feet.append(Trajectory3(self.stance_points[leg].copy()))
        q = RollPitchYaw(0.0, 0.0, self.yaw_des).ToQuaternion()
        torso = Orientation(np.array([q.w(), q.x(), q.y(), q.z()]), np.array([0.0, 0.0, command.yaw_rate]))
        # The gripper is carried: its initial pose held in the measured base frame.
        X_WB = RigidTransform(RotationMatrix(terms.R_WB), terms.p_WB)
        X_WG = X_WB @ self.nominal.X_BG
        qg = X_WG.rotation().ToQuaternion()
        w_B, v_B = terms.u[:3], terms.u[3:6]
        r = X_WG.translation() - terms.p_WB
        return WbcReferences(
            contact=contact,
            com=Trajectory3(np.asarray(p, float), np.asarray(v, float), np.asarray(a, float)),
            height=np.array([self.nominal.base_height, 0.0, 0.0]),
            torso=torso,
            feet=feet,
            gripper_p=Trajectory3(X_WG.translation(), v_B + np.cross(w_B, r)),
            gripper_R=Orientation(np.array([qg.w(), qg.x(), qg.y(), qg.z()]), w_B.copy()),
            gripper_wrench=np.zeros(6),
            gripper_mode=0,
        )


def _rot2(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])
