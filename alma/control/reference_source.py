"""`ScriptedReferences`: a LeafSystem that plays a scenario's `ReferencePlan` to the WBC ports.

At initialization it captures the "hold" references from the estimated state (COM, base
height and orientation, feet, gripper pose); every output is then hold + the plan's offsets
at the context time.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from alma.control.reference_plan import ReferencePlan, ReferencePlanner
from alma.control.references import PACKED_SIZE, PORT_SIZES, hold_references, pack, unpack
from alma.control.terms import DynamicsTerms
from alma.robot.model import load_robot_model


class ScriptedReferences(LeafSystem):
    def __init__(self, plan: ReferencePlan, mass_scales: dict | None = None):
        """`mass_scales`: per-body mass factors of the controller side's model (`DynamicsTerms`)."""
        super().__init__()
        self.set_name("scripted_references")
        plant, _, model = load_robot_model()
        self._model = model
        self._terms = DynamicsTerms(plant, model, mass_scales)
        self._planner = ReferencePlanner(plan)
        self._state_port = self.DeclareVectorInputPort("estimated_state", model.nq + model.nv)
        # The hold references as a vector (cheap to copy; an abstract value is deep-copied).
        self._hold = self.DeclareDiscreteState(PACKED_SIZE)
        self.DeclareInitializationDiscreteUpdateEvent(self._capture)
        for name, size in PORT_SIZES.items():
            self.DeclareVectorOutputPort(
                name,
                size,
                lambda context, out, name=name: out.SetFromVector(self._refs(context)[name]),
                prerequisites_of_calc={
                    self.time_ticket(),
                    self.discrete_state_ticket(self._hold),
                    self.input_port_ticket(self._state_port.get_index()),
                },
            )
        self._cache_key = None
        self._cache = None

    def _capture(self, context, state):
        state.get_mutable_vector(self._hold).SetFromVector(pack(self._measured_hold(context)))

    def _measured_hold(self, context):
        x = self._state_port.Eval(context)
        m = self._model
        return hold_references(self._terms.update(x[: m.nq], x[m.nq :]), m.legs)

    def _refs(self, context) -> dict[str, np.ndarray]:
        v = context.get_discrete_state(self._hold).get_value()
        t = context.get_time()
        key = (t, v.tobytes())  # (the hold too: two contexts may share a time)
        if self._cache_key == key and v[0] > 0.5:
            return self._cache
        hold = unpack(v)
        if hold is None:
            # Before (or during) initialization, e.g. evaluated by another system's
            # initialization event: the same hold references the capture will store.
            hold = self._measured_hold(context)
        self._cache = self._planner.evaluate(t, hold).port_vectors()
        self._cache_key = key
        return self._cache
