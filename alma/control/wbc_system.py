"""`WholeBodyController`: the LeafSystem adapter of the whole-body controller, at its real rate.

A periodic update at `rate_hz` (400 Hz by default) reads the estimated state, the contact
state and the references, runs one tick of the hierarchical QP and stores the torques, which
are held until the next tick. The tick is the `backend`'s pure step (`native`: the compiled
core `alma.control.native.NativeWholeBodyControl`; `python`: the reference
`alma.control.wbc.WholeBodyControl`) over the controller's memory, which is discrete state of
the Context (the named layout `wbc_status.memory_layout`, the same for both backends), as are
the hold references and the fallback bookkeeping: the system keeps nothing between updates
outside its Context. Reference inputs that are not connected hold the configuration measured
at the first tick (a WBC with no references stands still); an unconnected `contact_state` means
all feet in contact and the gripper free.

Optional inputs: `measured_joint_torques` (18; the payload observer's, else the last command)
and `estimator_status` (the state estimator's: once it says diverged, the fallback engages with
the reason "state estimator diverged", the estimator's reason code as its detail).
Outputs: `actuation` (18 τ_d, clamped to the effort limits), `torque_demand` (18 τ_d as
computed, before the clamp: the torque limits are judged on it), `contact_wrenches` (λ*: 4 × 3
foot forces + gripper wrench), `task_errors` (one per name in `wbc_config.TASK_NAMES`), `status`
(`wbc_status.STATUS`: [status code, solve time s, QP failures, fallback ticks, clamp ticks] — the
last three are totals since the start; a clamp tick has a joint whose τ_d exceeds its limit, the
fallback's included), `diagnostics` (`wbc_status.DIAGNOSTICS`: the fallback's engagements, the
first one's time and reason, speed spikes, the tick's and the update's cost),
`payload_estimate` (`estimation.payload.PayloadEstimate`: m̂, ĉ; zeros without identification).
Torque vectors are in `RobotModel.joint_names` order.
"""

from __future__ import annotations

import math
import time

import numpy as np
from pydrake.systems.framework import LeafSystem

from alma.control.native import NativeWholeBodyControl
from alma.control.references import PACKED_SIZE, PORT_SIZES, hold_references, pack, unpack
from alma.control.terms import DynamicsTerms
from alma.control.wbc import STATUS_FALLBACK, WholeBodyControl
from alma.control.wbc_config import TASK_NAMES, Wbc
from alma.control.wbc_status import (
    DIAGNOSTICS,
    DIAGNOSTICS_SIZE,
    FALLBACK_ESTIMATOR,
    FALLBACK_REASONS,
    LADDER_FIELDS,
    LADDER_MEMORY,
    STATUS_SIZE,
    count_qp_failure,
    fallback_reason,
)
from alma.estimation.estimator_layout import DIVERGED_REASONS
from alma.estimation.estimator_layout import STATUS as ESTIMATOR
from alma.estimation.payload import PayloadEstimate
from alma.robot.model import load_robot_model

_D = DIAGNOSTICS
ESTIMATOR_STATUS = "estimator_status"  # the optional input (the estimator's status port)
_DIVERGED = ESTIMATOR.index("diverged")
_PORT_SLICES = []  # the reference ports' slices of the references vector (PORT_SIZES order)
for _size in PORT_SIZES.values():
    _o = _PORT_SLICES[-1].stop if _PORT_SLICES else 0
    _PORT_SLICES.append(slice(_o, _o + _size))


def make_core(config: Wbc, plant, model):
    """The tick of `config.backend` (ValueError for an unknown one)."""
    if config.backend == "native":
        return NativeWholeBodyControl(plant, model, config)
    if config.backend == "python":
        return WholeBodyControl(plant, model, config)
    raise ValueError(f"controller.backend must be native or python, got {config.backend!r}")


class WholeBodyController(LeafSystem):
    def __init__(self, config: Wbc):
        super().__init__()
        self.set_name("whole_body_controller")
        plant, _, model = load_robot_model()
        self.core = make_core(config, plant, model)
        self.native = config.backend == "native"
        self.model = model
        self.config = config  # (configuration only: nothing here changes after construction)
        if self.native:  # (the hold capture's terms: the Python model, with the same mass errors)
            self.terms = DynamicsTerms(plant, model, self.core.mass_scales)
        else:
            self.terms = self.core.terms
        layout = self.core.memory_layout
        # m̂ and ĉ: adjacent in the memory, as the payload_estimate port lays them out
        self._pay = slice(layout["payload_mass"].start, layout["payload_c_G"].stop)
        assert self._pay.stop - self._pay.start == PayloadEstimate.SIZE
        self._spikes = layout["abort_speed_spikes"].start
        self._over = layout["over_speed"].start
        # the degradation ladder's counters: from the memory to the diagnostics port
        self._ladder_mem = np.array([layout[name].start for name in LADDER_MEMORY])
        self._ladder_diag = np.array([_D[name] for name in LADDER_FIELDS])
        self._nq, self._nj, self._nv = model.nq, model.n_joints, model.nv
        self._payload = config.payload.enabled
        self._state_port = self.DeclareVectorInputPort("estimated_state", model.nq + model.nv)
        self._ref_ports = [
            self.DeclareVectorInputPort(name, size) for name, size in PORT_SIZES.items()
        ]
        # optional: the joint torques measured over the last period (the payload observer's
        # input; unconnected, the controller's own last command stands in)
        self._tau_port = self.DeclareVectorInputPort("measured_joint_torques", model.n_joints)
        # optional: the state estimator's `estimator_status` (`estimator_layout.STATUS`); a
        # diverged estimate engages the fallback ("state estimator diverged", its reason code)
        self._est_port = self.DeclareVectorInputPort(ESTIMATOR_STATUS, ESTIMATOR.size)
        n = model.n_joints
        self._tau = self.DeclareDiscreteState(n)
        self._demand = self.DeclareDiscreteState(n)
        self._payload_state = self.DeclareDiscreteState(PayloadEstimate.SIZE)
        self._wrench = self.DeclareDiscreteState(3 * len(model.legs) + 6)
        self._errors = self.DeclareDiscreteState(len(TASK_NAMES))
        self._status = self.DeclareDiscreteState(STATUS_SIZE)
        self._diag = self.DeclareDiscreteState(DIAGNOSTICS_SIZE)
        # The controller's own state, one vector (one read per update): [the core's memory; the
        # hold references ([valid; port vectors]); the status and diagnostics counters as the
        # output ports show them; which inputs have a value, per reference port and the measured
        # torques (a port that has one keeps one: set once seen, the others asked each update)]
        m = self.core.memory_size
        self._mem = slice(0, m)
        self._hold = slice(m, m + PACKED_SIZE)
        self._stat = slice(self._hold.stop, self._hold.stop + STATUS_SIZE)
        self._dg = slice(self._stat.stop, self._stat.stop + DIAGNOSTICS_SIZE)
        self._has = slice(self._dg.stop, self._dg.stop + len(PORT_SIZES) + 1)
        initial = np.zeros(self._has.stop)
        initial[self._mem] = self.core.initial_memory()
        self._internal = self.DeclareDiscreteState(initial)
        self.DeclareInitializationDiscreteUpdateEvent(self._capture)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / config.rate_hz, 0.0, self._update)
        self.DeclareStateOutputPort("actuation", self._tau)
        self.DeclareStateOutputPort("torque_demand", self._demand)
        self.DeclareStateOutputPort("contact_wrenches", self._wrench)
        self.DeclareStateOutputPort("task_errors", self._errors)
        self.DeclareStateOutputPort("status", self._status)
        self.DeclareStateOutputPort("payload_estimate", self._payload_state)
        self.DeclareStateOutputPort("diagnostics", self._diag)

    def memory(self, context) -> np.ndarray:
        """The controller's memory in `context` (a view; layout `core.memory_layout`)."""
        return context.get_discrete_state(self._internal).get_value()[self._mem]

    def hold_references(self, context):
        """The references held for unconnected inputs (None before a finite state was seen)."""
        return unpack(context.get_discrete_state(self._internal).get_value()[self._hold])

    def _capture(self, context, state):
        """At initialization: the references that hold the measured configuration, and a
        first tick, so the torque output is meaningful before the first periodic update."""
        t0 = time.perf_counter()
        internal = state.get_mutable_value(self._internal)  # (pre-set to the current values)
        if self._capture_hold(context, internal):
            # Other systems' outputs are not initialized yet: the first tick holds.
            self._tick(context, state, internal, False, t0)

    def _capture_hold(self, context, internal: np.ndarray) -> bool:
        """The hold references of the measured state into `internal` (False: not finite)."""
        x = self._state_port.Eval(context)
        m = self.model
        if not np.all(np.isfinite(x)):
            return False
        hold = hold_references(self.terms.update(x[: m.nq], x[m.nq :]), m.legs)
        internal[self._hold] = pack(hold)
        return True

    def _update(self, context, state):
        t0 = time.perf_counter()
        internal = state.get_mutable_value(self._internal)  # (pre-set to the current values)
        if internal[self._hold.start] < 0.5:  # the initial state was not finite: nothing held yet
            self._capture_hold(context, internal)
        self._tick(context, state, internal, True, t0)

    def _references(self, context, hold, has, use_inputs: bool):
        """The references vector (inputs where they have values, else the hold) and the index
        of the first input that is not finite (then no references)."""
        if not use_inputs:
            return hold[1:], None
        parts = []
        for k, (port, sl) in enumerate(zip(self._ref_ports, _PORT_SLICES)):
            if has[k] or port.HasValue(context):
                has[k] = 1.0
                parts.append(port.Eval(context))
            else:
                parts.append(hold[1 + sl.start : 1 + sl.stop])
        refs = np.concatenate(parts)
        if math.isfinite(float(refs.sum())):
            return refs, None
        for k, sl in enumerate(_PORT_SLICES):  # (held parts are finite: they were checked)
            if not np.all(np.isfinite(refs[sl])):
                return None, k
        return None, 0  # (a sum overflowing to inf: report the first port)

    def _tick(self, context, state, internal: np.ndarray, use_inputs: bool, t0: float):
        x = self._state_port.Eval(context)
        q, u = x[: self._nq], x[self._nq :]
        memory = internal[self._mem]
        hold = internal[self._hold]
        core = self.core
        finite = hold[0] > 0.5 and math.isfinite(float(x.sum()))
        has = internal[self._has]
        refs, bad = self._references(context, hold, has, use_inputs) if finite else (None, None)
        t_in = time.perf_counter()
        detail = 0.0
        fallback = core.fallback_raw if self.native else core.fallback
        if not finite:
            res = fallback(None, None, "non-finite estimated state", memory)
        elif bad is not None:  # a reference input with NaN/inf: stay safe, say which
            res = fallback(q, u, f"non-finite input on port {list(PORT_SIZES)[bad]!r}", memory)
            detail = float(bad)
        elif (why := self._estimator_diverged(context)) > 0:  # the estimate is not to be trusted
            reason = DIVERGED_REASONS.get(int(why), "?")
            res = fallback(q, u, f"{FALLBACK_REASONS[FALLBACK_ESTIMATOR]}: {reason}", memory)
            detail = why
        else:
            now = float(context.get_time())
            if self._payload and not has[-1] and self._tau_port.HasValue(context):
                has[-1] = 1.0
            measure = self._payload and has[-1] and core.payload_wants_update(memory, now)
            tau_m = self._tau_port.Eval(context) if measure else None
            t_in = time.perf_counter()
            if self.native:
                res = core.step_raw(q, u, refs, tau_m, now, memory)
            else:
                res = core.step(q, u, unpack(np.concatenate(((1.0,), refs))), tau_m, now, memory)
        if self.native:
            flat, code, message, solve_s, clamped, times, _, _, memory = res
            nj = self._nj
            w = nj + 18
            e = w + self._nv + len(TASK_NAMES)
            tau, wrenches, errors, demand = flat[:nj], flat[nj:w], flat[w + self._nv : e], flat[e:]
            tick_s = times[3]
        else:
            out, memory = res
            tau, wrenches, errors, demand = out.tau, out.wrenches, out.task_errors, out.tau_demand
            code, message, solve_s, clamped = out.status, out.message, out.solve_time_s, out.clamped
            tick_s = out.timing["total"]
        internal[self._mem] = memory
        status = internal[self._stat]
        status[0] = code
        status[1] = solve_s
        if clamped > 0:
            status[4] += 1.0
        diag = internal[self._dg]
        if code:
            status[2] += count_qp_failure(code, message)
        if code == STATUS_FALLBACK:
            status[3] += 1.0
            self._fallback_bookkeeping(diag, message, detail, memory, float(context.get_time()))
        elif diag[_D["in_fallback"]] or diag[_D["last_reason"]]:
            diag[_D["in_fallback"]] = diag[_D["last_reason"]] = diag[_D["last_detail"]] = 0.0
        diag[_D["abort_speed_spikes"]] = memory[self._spikes]
        diag[self._ladder_diag] = memory[self._ladder_mem]
        diag[_D["tick_s"]] = tick_s
        diag[_D["inputs_s"]] = t_in - t0
        set_value = state.set_value
        set_value(self._tau, tau)
        set_value(self._demand, demand)
        if self._payload:
            set_value(self._payload_state, memory[self._pay])
        set_value(self._wrench, wrenches)
        set_value(self._errors, errors)
        set_value(self._status, status)
        diag[_D["update_s"]] = time.perf_counter() - t0  # (the whole update but the last write)
        set_value(self._diag, diag)

    def _estimator_diverged(self, context) -> float:
        """The estimator's divergence reason code (0: none, or no estimator connected)."""
        if not self._est_port.HasValue(context):
            return 0.0
        return float(self._est_port.Eval(context)[_DIVERGED])

    def _fallback_bookkeeping(self, diag, message: str, detail: float, memory, now: float) -> None:
        """The diagnostics of a fallback tick: its reason, and the engagement's count and time."""
        reason = fallback_reason(message)
        if reason == 3:  # (falling: the over-speed ticks)
            detail = memory[self._over]
        if not diag[_D["in_fallback"]]:
            diag[_D["fallback_engagements"]] += 1.0
            if diag[_D["fallback_engagements"]] == 1.0:
                diag[_D["fallback_first_s"]] = now
                diag[_D["fallback_first_reason"]] = reason
                diag[_D["fallback_first_detail"]] = detail
        diag[_D["last_reason"]], diag[_D["last_detail"]] = reason, detail
        diag[_D["in_fallback"]] = 1.0
