"""The whole-body controller's core: one tick of Table I (no Drake systems).

`WholeBodyControl.step(q, u, refs)` builds the dynamics terms, the contact layout and the
task hierarchy from the scenario's `Wbc` config, solves the cascade for ξ* = [u̇*; λ*] and
maps it to torques τ_d = M_j u̇* + h_j − J_s,jᵀ λ* (Sec. IV). Clamping τ_d to the limits is a
last resort, counted. When the highest level cannot be solved, or the input is not finite,
the output is the safe fallback: gravity compensation through the stance feet plus joint
damping — flagged and counted, never NaN.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from alma.control.gravity import contact_gravity_compensation
from alma.control.hqp import HierarchicalQP
from alma.control.references import WbcReferences
from alma.control.tasks import Layout, build_tasks, floor_limb_jacobians, stack_level, support_jacobian
from alma.control.terms import DynamicsTerms, Terms
from alma.control.wbc_config import TASK_NAMES, Wbc
from alma.robot.model import RobotModel

STATUS_OK, STATUS_LOWER_LEVEL_FAILED, STATUS_FALLBACK = 0, 1, 2
# The safe output: hold the last good joint posture with a soft PD + gravity compensation.
FALLBACK_KP = 60.0  # N·m/rad
FALLBACK_KD = 3.0  # N·m·s/rad


@dataclass
class TickContext:
    """What several task builders share within one tick."""

    J_s: np.ndarray
    tau_max: np.ndarray
    J_limb: dict  # limb -> (Jacobian with singular values floored, feedback scaling P | None)
    legs: tuple
    q_nominal: np.ndarray  # (18,) joint positions of the nominal pose
    limb_cols: dict  # limb -> its joints' columns in u


@dataclass
class WbcOutput:
    tau: np.ndarray  # (18,) τ_d
    wrenches: np.ndarray  # (18,) λ* as [LF f, RF f, LH f, RH f (3 each), gripper (6)], 0 if not in contact
    udot: np.ndarray  # (24,)
    status: int  # STATUS_*
    message: str
    solve_time_s: float
    task_errors: np.ndarray  # (len(TASK_NAMES),) ‖Aξ* − b‖ or max inequality violation; 0 if inactive
    clamped: int  # number of joints clamped to their limits this tick
    timing: dict = field(default_factory=dict)  # seconds: terms, tasks, levels (list), total


class WholeBodyControl:
    def __init__(self, plant, model: RobotModel, config: Wbc):
        unknown = [n for level in config.levels for n in level if n not in TASK_NAMES]
        if unknown:
            raise ValueError(f"controller.levels: unknown task(s) {unknown} (known: {', '.join(TASK_NAMES)})")
        self.model, self.config = model, config
        self.terms = DynamicsTerms(plant, model)
        self._solvers: dict[int, HierarchicalQP] = {}
        self._tau_max = np.asarray(model.effort_limit, float)
        v = model.v_start
        self._limb_cols = {leg: np.array([v[j] for j in js]) for leg, js in model.leg_joints.items()}
        self._limb_cols["arm"] = np.array([v[j] for j in model.arm_joints])
        self.last_terms: Terms | None = None
        self._q_nominal = model.nominal_joint_positions
        self._q_hold = self._q_nominal.copy()  # the joint posture the fallback holds

    def _solver(self, n: int) -> HierarchicalQP:
        s = self._solvers.get(n)
        if s is None:
            s = self._solvers[n] = HierarchicalQP(n, solver=self.config.solver, reg=self.config.regularization)
        return s

    def step(self, q: np.ndarray, u: np.ndarray, refs: WbcReferences) -> WbcOutput:
        t0 = time.perf_counter()
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(u))):
            return self._fallback(None, "non-finite estimated state", t0)
        t = self.terms.update(q, u)
        self.last_terms = t
        t1 = time.perf_counter()
        cfg = self.config
        if np.abs(u[6:]).max() > cfg.abort_joint_speed or t.R_WB[2, 2] < np.cos(cfg.abort_tilt):
            return self._fallback(t, "falling: joint speed or base tilt beyond the abort limits", t0)
        legs = self.model.legs
        stance = tuple(leg for i, leg in enumerate(legs) if refs.contact[i])
        L = Layout(self.model.nv, stance, bool(refs.contact[len(legs)]))
        J_s = support_jacobian(t, L)
        limbs = list(legs) + ["arm"]
        floored = floor_limb_jacobians([t.J_feet[leg] for leg in legs] + [t.J_G],
                                       [self._limb_cols[k] for k in limbs], self.config.sigma_min)
        ctx = TickContext(J_s, self._tau_max, dict(zip(limbs, floored)), legs, self._q_nominal, self._limb_cols)
        try:
            stacked = []
            for level in self.config.levels:
                rows = [r for name in level if (r := build_tasks(name, t, L, refs, self.config, ctx)) is not None]
                if rows:
                    stacked.append(stack_level(rows, L.n))
        except ValueError as e:  # a non-finite reference: say so, stay safe
            return self._fallback(t, f"bad reference: {e}", t0)
        levels = [[lv.task] for lv in stacked]
        t2 = time.perf_counter()
        result = self._solver(L.n).solve(levels)
        t3 = time.perf_counter()
        if not result.ok and result.failed_level == 0:
            return self._fallback(t, result.message, t0)
        xi = result.xi
        udot, lam = xi[: L.n_u], xi[L.n_u :]
        tau = t.M[6:] @ udot + t.h[6:] - J_s[:, 6:].T @ lam
        if not np.all(np.isfinite(tau)):  # the last guard: NaN never leaves the controller
            return self._fallback(t, f"non-finite torques from the solution ({result.message or 'ok'})", t0)
        # The torque-limit task lets τ sit on its limit up to the solver's tolerance; only a
        # real excess (a failed or softened level) counts as clamping.
        clamped = int(np.sum(np.abs(tau) > self._tau_max * (1 + 1e-6) + 1e-6))
        if self.config.torque_clamp:
            tau = np.clip(tau, -self._tau_max, self._tau_max)
        errors = self._task_errors(stacked, xi)
        self._q_hold = q[7:].copy()
        timing = {
            "terms": t1 - t0,
            "tasks": t2 - t1,
            "levels": [r.time_s for r in result.levels],
            "solve": t3 - t2,
            "total": time.perf_counter() - t0,
        }
        return WbcOutput(
            tau=tau,
            wrenches=self._wrenches(L, lam),
            udot=udot,
            status=STATUS_OK if result.ok else STATUS_LOWER_LEVEL_FAILED,
            message=result.message if not result.ok else "",
            solve_time_s=t3 - t2,
            task_errors=errors,
            clamped=clamped,
            timing=timing,
        )

    def _wrenches(self, L: Layout, lam: np.ndarray) -> np.ndarray:
        out = np.zeros(3 * len(self.model.legs) + 6)
        for i, leg in enumerate(self.model.legs):
            if leg in L.stance:
                out[3 * i : 3 * i + 3] = lam[3 * L.stance.index(leg) : 3 * L.stance.index(leg) + 3]
        if L.gripper_contact:
            out[-6:] = lam[3 * len(L.stance) :]
        return out

    @staticmethod
    def _task_errors(stacked, xi) -> np.ndarray:
        """Per task: ‖A ξ* − b‖, or its worst inequality violation max(C ξ* − d, 0)."""
        errors = np.zeros(len(TASK_NAMES))
        for level in stacked:
            task = level.task
            r_eq = task.A @ xi - task.b
            r_in = task.C @ xi - task.d
            for name, (se, si) in level.spans.items():
                e = r_eq[se]
                err = float(np.sqrt(e @ e))
                if si.stop > si.start:
                    err = max(err, float(r_in[si].max()))
                errors[TASK_NAMES.index(name)] = err
        return errors

    def _fallback(self, t: Terms | None, message: str, t0: float) -> WbcOutput:
        """Safe output: hold the last good joint posture (soft PD) with gravity compensation
        through all feet; zero torque when even the state is not finite."""
        n = self.model.n_joints
        tau = np.zeros(n)
        if t is not None:
            J_c = np.vstack([t.J_feet[leg] for leg in self.model.legs])
            tau_g, _ = contact_gravity_compensation(t.g, J_c)
            tau = tau_g + FALLBACK_KP * (self._q_hold - t.q[7:]) - FALLBACK_KD * t.u[6:]
            tau = np.clip(np.nan_to_num(tau, nan=0.0, posinf=0.0, neginf=0.0), -self._tau_max, self._tau_max)
        return WbcOutput(
            tau=tau,
            wrenches=np.zeros(3 * len(self.model.legs) + 6),
            udot=np.zeros(self.model.nv),
            status=STATUS_FALLBACK,
            message=message,
            solve_time_s=0.0,
            task_errors=np.zeros(len(TASK_NAMES)),
            clamped=0,
            timing={"total": time.perf_counter() - t0},
        )
