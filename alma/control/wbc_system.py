"""`WholeBodyController`: the LeafSystem adapter of `wbc.WholeBodyControl`, at its real rate.

A periodic update at `rate_hz` (400 Hz by default) reads the estimated state, the contact
state and the references, runs one tick of the hierarchical QP and stores the torques, which
are held until the next tick. Reference inputs that are not connected hold the configuration
measured at the first tick (a WBC with no references stands still); an unconnected
`contact_state` means all feet in contact and the gripper free.

Optional input: `measured_joint_torques` (18; the payload observer's, else the last command).
Outputs: `actuation` (18 τ_d, clamped to the effort limits), `torque_demand` (18 τ_d as
computed, before the clamp: the torque limits are judged on it), `contact_wrenches` (λ*: 4 × 3
foot forces + gripper wrench), `task_errors` (one per name in `wbc_config.TASK_NAMES`), `status`
([status code, solve time s, QP failures, fallback ticks, clamp ticks] — the last three are
totals since the start; a clamp tick has a joint whose τ_d exceeds its limit, the fallback's
included), `payload_estimate` (`estimation.payload.PayloadEstimate`: m̂, ĉ; zeros without
identification). Torque vectors are in `RobotModel.joint_names` order.
"""

from __future__ import annotations

import math
import time
import weakref

import numpy as np
from pydrake.systems.framework import LeafSystem

from alma.control.references import (
    PACKED_SIZE,
    PORT_SIZES,
    WbcReferences,
    from_port_vectors,
    hold_references,
    pack,
    unpack,
)
from alma.control.wbc import STATUS_FALLBACK, STATUS_LOWER_LEVEL_FAILED, WholeBodyControl
from alma.control.wbc_config import TASK_NAMES, Wbc
from alma.estimation.payload import PayloadEstimate
from alma.robot.model import load_robot_model

STATUS_SIZE = 5
MAX_EVENTS = 100  # fallback engagements kept for the metrics


class WholeBodyController(LeafSystem):
    def __init__(self, config: Wbc):
        super().__init__()
        self.set_name("whole_body_controller")
        plant, _, model = load_robot_model()
        self.core = WholeBodyControl(plant, model, config)
        self.model = model
        self._config = config
        self._state_port = self.DeclareVectorInputPort("estimated_state", model.nq + model.nv)
        self._ref_ports = {
            name: self.DeclareVectorInputPort(name, size) for name, size in PORT_SIZES.items()
        }
        # optional: the joint torques measured over the last period (the payload observer's
        # input; unconnected, the controller's own last command stands in)
        self._tau_port = self.DeclareVectorInputPort("measured_joint_torques", model.n_joints)
        n = model.n_joints
        self._tau = self.DeclareDiscreteState(n)
        self._demand = self.DeclareDiscreteState(n)
        self._payload = self.DeclareDiscreteState(PayloadEstimate.SIZE)
        self._wrench = self.DeclareDiscreteState(3 * len(model.legs) + 6)
        self._errors = self.DeclareDiscreteState(len(TASK_NAMES))
        self._status = self.DeclareDiscreteState(STATUS_SIZE)
        # The hold references as one vector ([valid; port vectors]): discrete state is cheap to
        # copy at every update, where an abstract (Python) value would be deep-copied.
        self._hold = self.DeclareDiscreteState(PACKED_SIZE)
        self.DeclareInitializationDiscreteUpdateEvent(self._capture)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / config.rate_hz, 0.0, self._update)
        self.DeclareStateOutputPort("actuation", self._tau)
        self.DeclareStateOutputPort("torque_demand", self._demand)
        self.DeclareStateOutputPort("contact_wrenches", self._wrench)
        self.DeclareStateOutputPort("task_errors", self._errors)
        self.DeclareStateOutputPort("status", self._status)
        self.DeclareStateOutputPort("payload_estimate", self._payload)
        self.last_output = None
        self.last_update_s: float | None = None
        # (time, message) each time the fallback engages: why the controller went safe
        self.fallback_events: list[tuple[float, str]] = []
        self._in_fallback = False
        self._hold_cache = None  # (packed hold vector, its WbcReferences)
        self._connected_for = (
            weakref.WeakKeyDictionary()
        )  # context -> which reference inputs have values

    def _capture(self, context, state):
        """At initialization: the references that hold the measured configuration, and a
        first tick, so the torque output is meaningful before the first periodic update."""
        hold = self._capture_hold(context, state)
        if hold is not None:
            # Other systems' outputs are not initialized yet: the first tick holds.
            self._tick(context, state, hold, use_inputs=False)

    def _capture_hold(self, context, state) -> WbcReferences | None:
        x = self._state_port.Eval(context)
        m = self.model
        if not np.all(np.isfinite(x)):
            return None
        hold = hold_references(self.core.terms.update(x[: m.nq], x[m.nq :]), m.legs)
        state.get_mutable_vector(self._hold).SetFromVector(pack(hold))
        return hold

    def _stored_hold(self, context) -> WbcReferences | None:
        v = context.get_discrete_state(self._hold).get_value()
        cached = self._hold_cache
        if cached is not None and np.array_equal(cached[0], v):  # (unpacked once, not per tick)
            return cached[1]
        hold = unpack(v)
        self._hold_cache = (v.copy(), hold)
        return hold

    def _connected(self, context) -> tuple:
        """Which reference inputs have a value (connected or fixed): asked once per context
        (held weakly: a new context, even at a reused address, is asked again)."""
        flags = self._connected_for.get(context)
        if flags is None:
            flags = self._connected_for[context] = tuple(
                p.HasValue(context) for p in self._ref_ports.values()
            )
        return flags

    def _references(
        self, context, hold, use_inputs: bool = True
    ) -> tuple[WbcReferences | None, str | None]:
        """The references (inputs where they have values, else the hold) and the name of the
        first input that is not finite (then no references)."""
        vectors, held = {}, None
        connected = self._connected(context) if use_inputs else (False,) * len(self._ref_ports)
        for (name, port), has_value in zip(self._ref_ports.items(), connected):
            if has_value:
                vectors[name] = port.Eval(context)
            else:
                held = held or hold.port_vectors()
                vectors[name] = held[name]
            if has_value and not math.isfinite(float(vectors[name].sum())):
                return None, name
        return from_port_vectors(vectors), None

    def _update(self, context, state):
        t0 = time.perf_counter()
        hold = self._stored_hold(context)
        if hold is None:  # the initial state was not finite: there is nothing to hold yet
            hold = self._capture_hold(context, state)
        self._tick(context, state, hold)
        self.last_update_s = time.perf_counter() - t0  # the whole update, for `alma bench wbc`

    def _tick(self, context, state, hold, use_inputs: bool = True):
        x = self._state_port.Eval(context)
        m = self.model
        q, u = x[: m.nq], x[m.nq :]
        finite = math.isfinite(float(x.sum())) and hold is not None
        refs, bad = self._references(context, hold, use_inputs) if finite else (None, None)
        payload = self.core.payload  # the measured torques matter only while it identifies
        if not finite:
            out = self.core._fallback(None, "non-finite estimated state", time.perf_counter())
        elif bad is not None:  # a reference input with NaN/inf: stay safe, say which
            out = self.core._fallback(
                self.core.terms.update(q, u),
                f"non-finite input on port {bad!r}",
                time.perf_counter(),
            )
        else:
            now = float(context.get_time())
            tau_m = (
                self._tau_port.Eval(context)
                if payload is not None
                and payload.wants_update(now)
                and self._tau_port.HasValue(context)
                else None
            )
            out = self.core.step(q, u, refs, tau_m, now)
        self.last_output = out
        fallback = out.status == STATUS_FALLBACK
        if fallback and not self._in_fallback and len(self.fallback_events) < MAX_EVENTS:
            self.fallback_events.append((float(context.get_time()), out.message))
        self._in_fallback = fallback
        status = context.get_discrete_state(self._status).get_value().copy()
        status[0] = out.status
        status[1] = out.solve_time_s
        status[2] += (
            out.status == STATUS_LOWER_LEVEL_FAILED
            or out.status == STATUS_FALLBACK
            and "failed" in out.message
        )
        status[3] += out.status == STATUS_FALLBACK
        status[4] += out.clamped > 0
        state.get_mutable_vector(self._tau).SetFromVector(out.tau)
        state.get_mutable_vector(self._demand).SetFromVector(out.tau_demand)
        if payload is not None:
            state.get_mutable_vector(self._payload).SetFromVector(payload.estimate.to_vector())
        state.get_mutable_vector(self._wrench).SetFromVector(out.wrenches)
        state.get_mutable_vector(self._errors).SetFromVector(out.task_errors)
        state.get_mutable_vector(self._status).SetFromVector(status)
