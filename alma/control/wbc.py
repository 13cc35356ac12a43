"""The whole-body controller's core: one tick of Table I (no Drake systems).

`WholeBodyControl.step(q, u, refs)` builds the dynamics terms, the contact layout and the
task hierarchy from the scenario's `Wbc` config, solves the cascade for ξ* = [u̇*; λ*] and
maps it to torques τ_d = M_j u̇* + h_j − J_s,jᵀ λ* (Sec. IV). Clamping τ_d to the limits is a
last resort, counted; `WbcOutput.tau_demand` keeps τ_d as computed, before the clamp (the
metrics judge the torque limits on it, not on the clamped τ). When the highest level cannot be
solved, or the input is not finite, the output is the safe fallback: gravity compensation
through the stance feet plus joint damping — flagged and counted, never NaN.

The tick is a pure step over a flat memory vector, ``step(q, u, refs, tau_measured, now,
memory) -> (WbcOutput, memory)``: every bit of state (hold posture, last τ, counters, the arm's
momentum observer, the payload estimate) is in `memory`, laid out by name
(`wbc_status.memory_layout`, the compiled core's layout too), so one Context serves both
backends. `StatefulWholeBodyControl` keeps a memory itself (tests, benchmarks).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.multibody.tree import BodyIndex
from scipy.linalg.lapack import dpotrf as _dpotrf

from alma.control.assembly import assemble
from alma.control.gravity import contact_gravity_compensation
from alma.control.hqp import HierarchicalQP
from alma.control.references import GRIPPER_MOTION, WbcReferences
from alma.control.tasks import (
    Layout,
    Limb,
    Structure,
    Tick,
    floor_limb_jacobians,
    support_jacobian,
    wrench_mode,
)
from alma.control.terms import DynamicsTerms, Terms
from alma.control.wbc_config import TASK_NAMES, Wbc
from alma.control.wbc_ladder import arm_yield_update, hold_output, priority_one_violation
from alma.control.wbc_status import (  # noqa: F401 - the status codes, re-exported
    STATUS_FALLBACK,
    STATUS_LOWER_LEVEL_FAILED,
    STATUS_OK,
    STATUS_PRIORITY1_RELAXED,
    STATUS_SOLVER_HOLD,
    memory_layout,
)
from alma.estimation.limb_observer import observer_force, observer_update
from alma.estimation.payload import (
    add_point_mass,
    identifier_update,
    identifier_wants_update,
    point_mass_terms,
)
from alma.robot.model import RobotModel

# The safe output: hold the last good joint posture with a soft PD + gravity compensation.
FALLBACK_KP = 60.0  # N·m/rad
FALLBACK_KD = 3.0  # N·m·s/rad


@dataclass
class WbcOutput:
    tau: np.ndarray  # (18,) τ_d as applied: clamped to the effort limits
    tau_demand: np.ndarray  # (18,) τ_d as computed, before the clamp (the fallback's too)
    wrenches: (
        np.ndarray
    )  # (18,) λ* as [LF f, RF f, LH f, RH f (3 each), gripper (6)], 0 if not in contact
    udot: np.ndarray  # (24,)
    status: int  # STATUS_*
    message: str
    solve_time_s: float
    task_errors: (
        np.ndarray
    )  # (len(TASK_NAMES),) ‖Aξ* − b‖ or max inequality violation; 0 if inactive
    clamped: int  # number of joints clamped to their limits this tick
    timing: dict = field(default_factory=dict)  # seconds: terms, tasks, levels (list), total


def model_mass_scales(plant, config: Wbc) -> dict | None:
    """Per-body mass factors 1 + U(−e, e) of a deliberately wrong controller model (None: exact)."""
    e = float(config.model_mass_error)
    if e == 0.0:
        return None
    if not (0.0 < e < 1.0):
        raise ValueError(f"controller.model_mass_error must be in [0, 1), got {e!r}")
    rng = np.random.default_rng(int(config.model_mass_seed))
    bodies = [
        plant.get_body(BodyIndex(i)) for i in range(1, plant.num_bodies())
    ]  # (0 is the world)
    return {b.name(): 1.0 + rng.uniform(-e, e) for b in bodies if b.default_mass() > 0}


class WholeBodyControl:
    def __init__(self, plant, model: RobotModel, config: Wbc):
        unknown = [n for level in config.levels for n in level if n not in TASK_NAMES]
        if unknown:
            raise ValueError(
                f"controller.levels: unknown task(s) {unknown} (known: {', '.join(TASK_NAMES)})"
            )
        self.model, self.config = model, config
        self.terms = DynamicsTerms(plant, model, model_mass_scales(plant, config))
        self._solvers: dict[int, HierarchicalQP] = {}
        self._tau_max = np.asarray(model.effort_limit, float)
        self._v_max = config.joint_speed_limit_fraction * np.asarray(model.v_limit, float)
        self._arm_joints = np.array([model.joint_names.index(j) for j in model.arm_joints])
        v = model.v_start
        self._limb_cols = {
            leg: np.array([v[j] for j in js]) for leg, js in model.leg_joints.items()
        }
        self._limb_cols["arm"] = np.array([v[j] for j in model.arm_joints])
        self.last_terms: Terms | None = None
        self._q_nominal = model.nominal_joint_positions
        self._tau_tol = self._tau_max * (1 + 1e-6) + 1e-6
        self._cos_abort_tilt = float(np.cos(config.abort_tilt))
        self._assemblies: dict = {}
        self._layouts: dict = {}
        self._wrench_index: dict = {}
        # the legs' columns of the stacked foot Jacobians, and the mask of their diagonal blocks
        self._leg_col_list = [self._limb_cols[leg] for leg in model.legs]
        flat = np.concatenate(self._leg_col_list)
        contiguous = np.array_equal(flat, np.arange(flat[0], flat[0] + len(flat)))
        self._leg_cols_flat = slice(int(flat[0]), int(flat[0]) + len(flat)) if contiguous else flat
        n_l = len(flat)
        self._leg_mask = np.zeros((3 * len(model.legs), n_l))
        c = 0
        for k, cols in enumerate(self._leg_col_list):
            self._leg_mask[3 * k : 3 * k + 3, c : c + len(cols)] = 1.0
            c += len(cols)
        # An unmodelled gripper payload, identified from the arm's torques and carried (config.payload)
        pc = config.payload
        self._arm_act = np.array([model.actuator_index[j] for j in model.arm_joints])
        self._tau_u = np.zeros(model.nv)  # Sᵀτ on the arm's rows (scratch: set before each use)
        if pc.enabled and not (pc.observer_gain > 0 and math.isfinite(pc.observer_gain)):
            raise ValueError(f"observer gain must be > 0, got {pc.observer_gain}")
        n_arm = len(self._limb_cols["arm"])
        self.memory_layout = memory_layout(model.n_joints, model.nv, n_arm)
        self.memory_size = max(s.stop for s in self.memory_layout.values())
        self._arm_group = (slice(0, n_arm),)
        s2 = config.sigma_min**2
        self._s2I_legs = s2 * np.eye(n_l)
        self._s2I_arm = s2 * np.eye(len(self._limb_cols["arm"]))

    def initial_memory(self) -> np.ndarray:
        """Memory before the first tick: hold the nominal joint posture, nothing observed yet."""
        m = np.zeros(self.memory_size)
        m[self.memory_layout["q_hold"]] = self._q_nominal
        return m

    def memory_view(self, memory: np.ndarray) -> dict[str, np.ndarray]:
        """Named views (no copies) of a memory vector."""
        return {name: memory[s] for name, s in self.memory_layout.items()}

    def payload_wants_update(self, memory, now: float) -> bool:
        """Whether the tick at `now` reads the measured torques (the payload identifies)."""
        if not self.config.payload.enabled:
            return False
        m = self.memory_view(memory)
        return identifier_wants_update(self._payload_views(m), self.config.payload.until_s, now)

    @staticmethod
    def _payload_views(m: dict) -> dict:
        return {
            "started": m["payload_started"],
            "t": m["payload_t"],
            "mass": m["payload_mass"],
            "c_G": m["payload_c_G"],
            "N": m["payload_N"].reshape(3, 3),
            "b": m["payload_b"],
        }

    def _solver(self, n: int) -> HierarchicalQP:
        s = self._solvers.get(n)
        if s is None:
            s = self._solvers[n] = HierarchicalQP(
                n, solver=self.config.solver, reg=self.config.regularization
            )
        return s

    def _limbs(self, t: Terms) -> list:
        """Limb Jacobians with singular values floored (IV-C): legs in order, then the arm.

        The common case (nothing to floor) is proven by one Cholesky factorisation per limb
        kind: the legs' blocks of the stacked foot Jacobians form a block-diagonal matrix
        B (a foot does not move with another leg's joints), and BᵀB − σ_min² I is positive
        definite iff every leg's σ_min exceeds the floor; likewise the arm's block of J_G."""
        sigma = self.config.sigma_min
        J = t.J_feet_all
        legs = arm = None
        if sigma > 0:
            B = J[:, self._leg_cols_flat] * self._leg_mask
            G = B.T @ B
            G -= self._s2I_legs
            if _dpotrf(G, overwrite_a=1)[1] != 0:
                legs = floor_limb_jacobians(list(t.J_feet.values()), self._leg_col_list, sigma)
            B = t.J_G[:, self._limb_cols["arm"]]
            G = B.T @ B
            G -= self._s2I_arm
            if _dpotrf(G, overwrite_a=1)[1] != 0:
                arm = floor_limb_jacobians([t.J_G], [self._limb_cols["arm"]], sigma)[0]
        if legs is None:
            legs = [Limb(J[3 * i : 3 * i + 3], None, None) for i in range(len(self.model.legs))]
        legs.append(arm or Limb(t.J_G, None, None))
        return legs

    def _structure(self, S: Structure):
        """The assembled hierarchy of a contact structure (cached: structures repeat)."""
        a = self._assemblies.get(S)
        if a is None:
            if len(self._assemblies) > 256:  # (bounded: singular patterns could vary a lot)
                self._assemblies.clear()
            a = self._assemblies[S] = assemble(self.config.levels, S, self.config, self._limb_cols)
        return a

    def _carry_payload(
        self, t: Terms, refs: WbcReferences, tau_measured, now: float, m: dict
    ) -> None:
        """Identify the gripper payload (arm momentum observer → `identifier_update`) and put its
        point mass into M, h and g (alma.estimation.payload); state in the memory views `m`."""
        R_WG = t.X_WG.rotation().matrix()
        pc = self.config.payload
        ps = self._payload_views(m)
        if identifier_wants_update(ps, pc.until_s, now):  # (held after the identification window)
            tau = m["tau_last"] if tau_measured is None else tau_measured
            if not math.isfinite(float(np.sum(tau))):
                tau = m["tau_last"]
            arm = self._limb_cols["arm"]
            self._tau_u[arm] = tau[self._arm_act]
            obs = {
                "running": m["observer_running"],
                "t": m["observer_t"],
                "M": m["observer_M"].reshape(len(arm), -1),
                "h": m["observer_h"],
                "u": m["observer_u"],
                "r": m["observer_r"],
            }
            observer_update(
                obs, arm, self._arm_group, pc.observer_gain, now, t.M, t.h, t.u, self._tau_u
            )
            free = refs.gripper_mode == GRIPPER_MOTION and not refs.contact[len(self.model.legs)]
            w = observer_force(obs["r"], t.J_G, arm, 0.02)
            identifier_update(
                ps,
                now,
                w,
                R_WG,
                free,
                pc.time_constant_s,
                pc.max_mass_kg,
                pc.max_offset_m,
                pc.until_s,
            )
        mass = float(ps["mass"][0])
        if mass > 0.0:
            J_p, Jdu_p = point_mass_terms(t.J_G, t.Jdu_G, t.V_WG, R_WG, ps["c_G"].copy())
            t.M, t.h, t.g = add_point_mass(t.M, t.h, t.g, mass, J_p, Jdu_p)

    def step(
        self,
        q: np.ndarray,
        u: np.ndarray,
        refs: WbcReferences,
        tau_measured: np.ndarray | None,
        now: float | None,
        memory: np.ndarray,
    ) -> tuple[WbcOutput, np.ndarray]:
        """One tick at (q, u) with the references; `tau_measured`: the joint torques measured
        over the last period (None: the last command), `now`: the time (None: ticks / rate).
        `memory` is not changed: the new memory is returned beside the output."""
        memory = np.array(memory, float)
        return self._step(q, u, refs, tau_measured, now, memory, self.memory_view(memory)), memory

    def fallback(self, q, u, message: str, memory) -> tuple[WbcOutput, np.ndarray]:
        """The safe output alone (posture hold + gravity compensation; zero torque without a
        state); the new memory beside it."""
        memory = np.array(memory, float)
        t = None if q is None or u is None else self.terms.update(q, u)
        return self._fallback(t, message, time.perf_counter(), self.memory_view(memory)), memory

    def _step(self, q, u, refs: WbcReferences, tau_measured, now, memory, m: dict) -> WbcOutput:
        t0 = time.perf_counter()
        m["ticks"][0] += 1.0
        if not (math.isfinite(float(q.sum())) and math.isfinite(float(u.sum()))):
            return self._fallback(None, "non-finite estimated state", t0, m)
        t = self.terms.update(q, u)
        self.last_terms = t  # (for inspection only: nothing reads it back)
        cfg = self.config
        if np.abs(u[6:]).max() > cfg.abort_joint_speed:  # (counted, not acted on: rung c)
            m["over_speed"][0] += 1.0
        elif m["over_speed"][0]:
            m["abort_speed_spikes"][0] += m["over_speed"][0]
            m["over_speed"][0] = 0.0
        if t.R_WB[2, 2] < self._cos_abort_tilt:
            return self._fallback(t, "falling: base tilt beyond the abort limit", t0, m)
        if cfg.payload.enabled:
            now = (m["ticks"][0] - 1) / cfg.rate_hz if now is None else now
            self._carry_payload(t, refs, tau_measured, now, m)
        t1 = time.perf_counter()
        contact = refs.contact
        key = (tuple(bool(c) for c in contact), refs.gripper_mode)
        layout = self._layouts.get(key)
        if layout is None:
            legs = self.model.legs
            stance = tuple(leg for i, leg in enumerate(legs) if contact[i])
            L = Layout(self.model.nv, stance, bool(contact[len(legs)]))
            layout = self._layouts[key] = (L, wrench_mode(refs, L))
        L, wm = layout
        limbs = self._limbs(t)
        floored = tuple(0 if limb.S is None else len(limb.S[1]) for limb in limbs)
        S = Structure(L, self.model.legs, wm, bool(cfg.torso_adaptation), floored)
        J_s = support_jacobian(t, L)
        tick = Tick(t, refs, J_s, limbs, self._tau_max, self._q_nominal, cfg, self._v_max)
        tick.arm_yield = float(m["arm_yield"][0])
        m["arm_yield_ticks"][0] += tick.arm_yield
        try:
            assembled = self._structure(S)
            tasks = [level.fill(tick) for level in assembled]
        except ValueError as e:  # a non-finite reference (or bad gains): say so, stay safe
            return self._fallback(t, f"bad reference: {e}", t0, m)
        t2 = time.perf_counter()
        result = self._solver(L.n).solve([[task] for task in tasks])
        t3 = time.perf_counter()
        if not result.ok and result.failed_level == 0:  # rung c: hold, then the fallback
            m["solver_errors"][0] += 1.0
            if m["solver_errors"][0] > cfg.solver_error_ticks:
                return self._fallback(t, result.message, t0, m)
            m["solver_hold_ticks"][0] += 1.0
            out = WbcOutput(**hold_output(m["tau_last"], self.model, result.message))
            out.timing = {"total": time.perf_counter() - t0}
            return out
        m["solver_errors"][0] = 0.0
        relaxed = (
            priority_one_violation(result.levels[0], tasks[0], assembled[0])
            if result.levels
            else None
        )
        if relaxed is not None:  # rung a: its minimum-violation solution, the rows named
            m["relaxed_ticks"][0] += 1.0
            m["relaxed_task"][0], m["relaxed_row"][0] = relaxed[1], relaxed[2]
        xi = result.xi
        n_u = L.n_u
        udot, lam = xi[:n_u], xi[n_u:]
        tau = t.M[6:] @ udot + t.h[6:] - lam @ J_s[:, 6:]
        if not math.isfinite(float(tau.sum())):  # the last guard: NaN never leaves the controller
            why = f"non-finite torques from the solution ({result.message or 'ok'})"
            return self._fallback(t, why, t0, m)
        # The torque-limit task lets τ sit on its limit up to the solver's tolerance; only a
        # real excess (a failed or softened level) counts as clamping.
        tau_demand = tau.copy()
        clamped = int(np.count_nonzero(np.abs(tau) > self._tau_tol))
        if cfg.torque_clamp:  # (also the solver-tolerance excess below the count's threshold)
            np.clip(tau, -self._tau_max, self._tau_max, out=tau)
        errors = np.zeros(len(TASK_NAMES))
        for level in assembled[: len(result.levels)]:
            level.errors(xi, errors)
        self._arm_yield(t.u, udot, tau_demand, errors, S, m)
        m["q_hold"][:] = q[7:]
        m["tau_last"][:] = tau
        t4 = time.perf_counter()
        status = STATUS_OK if result.ok else STATUS_LOWER_LEVEL_FAILED
        message = result.message if not result.ok else ""
        if relaxed is not None:
            status = STATUS_PRIORITY1_RELAXED
            message = relaxed[0] + (f"; {message}" if message else "")
        return WbcOutput(
            tau=tau,
            tau_demand=tau_demand,
            wrenches=self._wrenches(L, lam),
            udot=udot,
            status=status,
            message=message,
            solve_time_s=t3 - t2,
            task_errors=errors,
            clamped=clamped,
            timing={
                "terms": t1 - t0,
                "tasks": t2 - t1,
                "levels": [r.time_s for r in result.levels],
                "paths": [r.path or r.status for r in result.levels],
                "solve": t3 - t2,
                "total": t4 - t0,
            },
        )

    def _arm_yield(self, u, udot, tau_demand, errors, S: Structure, m: dict) -> None:
        """Rung b (`wbc_ladder.arm_yield_update`): whether the arm yields next tick."""
        a = self._arm_joints
        y = arm_yield_update(
            self.config,
            S.wrench_mode,
            errors,
            np.abs(u[6:][a] + udot[6:][a] / self.config.rate_hz) / self._v_max[a],
            np.abs(tau_demand[a]) / self._tau_max[a],
        )
        m["arm_yield"][0] = y

    def _wrenches(self, L: Layout, lam: np.ndarray) -> np.ndarray:
        """λ* in the output layout [LF f, RF f, LH f, RH f, gripper wrench], 0 where not in contact."""
        idx = self._wrench_index.get(L)
        if idx is None:
            legs = self.model.legs
            rows = [np.arange(3 * legs.index(leg), 3 * legs.index(leg) + 3) for leg in L.stance]
            if L.gripper_contact:
                rows.append(np.arange(3 * len(legs), 3 * len(legs) + 6))
            idx = self._wrench_index[L] = (
                np.concatenate(rows) if rows else np.zeros(0, dtype=np.intp)
            )
        out = np.zeros(3 * len(self.model.legs) + 6)
        out[idx] = lam
        return out

    def _fallback(self, t: Terms | None, message: str, t0: float, m: dict) -> WbcOutput:
        """Safe output: hold the last good joint posture (soft PD) with gravity compensation
        through all feet; zero torque when even the state is not finite. Clamped to the limits
        like τ_d (`tau_demand`: before the clamp, counted in `clamped`)."""
        n = self.model.n_joints
        demand = np.zeros(n)
        if t is not None:
            J_c = np.vstack([t.J_feet[leg] for leg in self.model.legs])
            tau_g, _ = contact_gravity_compensation(t.g, J_c)
            demand = tau_g + FALLBACK_KP * (m["q_hold"] - t.q[7:]) - FALLBACK_KD * t.u[6:]
            demand = np.nan_to_num(demand, nan=0.0, posinf=0.0, neginf=0.0)
        tau = np.clip(demand, -self._tau_max, self._tau_max)
        m["tau_last"][:] = tau
        return WbcOutput(
            tau=tau,
            tau_demand=demand,
            wrenches=np.zeros(3 * len(self.model.legs) + 6),
            udot=np.zeros(self.model.nv),
            status=STATUS_FALLBACK,
            message=message,
            solve_time_s=0.0,
            task_errors=np.zeros(len(TASK_NAMES)),
            clamped=int(np.count_nonzero(np.abs(demand) > self._tau_tol)),
            timing={"total": time.perf_counter() - t0},
        )
