"""`ScriptedReferences`: a LeafSystem that plays a scenario's `ReferencePlan` to the WBC ports.

At initialization it captures the "hold" references from the estimated state (COM, base
height and orientation, feet, gripper pose); every output is then hold + the plan's offsets
at the context time.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from alma.control.reference_plan import ReferencePlan, ReferencePlanner
from alma.control.references import PORT_SIZES, hold_references
from alma.control.terms import DynamicsTerms
from alma.robot.model import load_robot_model


class ScriptedReferences(LeafSystem):
    def __init__(self, plan: ReferencePlan):
        super().__init__()
        self.set_name("scripted_references")
        plant, _, model = load_robot_model()
        self._model = model
        self._terms = DynamicsTerms(plant, model)
        self._planner = ReferencePlanner(plan)
        self._state_port = self.DeclareVectorInputPort("estimated_state", model.nq + model.nv)
        self._hold = self.DeclareAbstractState(AbstractValue.Make(None))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._capture)
        for name, size in PORT_SIZES.items():
            self.DeclareVectorOutputPort(
                name, size, lambda context, out, name=name: out.SetFromVector(self._refs(context)[name]),
                prerequisites_of_calc={self.time_ticket(), self.abstract_state_ticket(self._hold)},
            )
        self._cache_key = None
        self._cache = None

    def _capture(self, context, state):
        x = self._state_port.Eval(context)
        m = self._model
        hold = hold_references(self._terms.update(x[: m.nq], x[m.nq :]), m.legs)
        state.get_mutable_abstract_state(self._hold).set_value(hold)

    def _refs(self, context) -> dict[str, np.ndarray]:
        hold = context.get_abstract_state(self._hold).get_value()
        if hold is None:
            # Before (or during) initialization, e.g. evaluated by another system's
            # initialization event: the same hold references the capture will store.
            x = self._state_port.Eval(context)
            m = self._model
            hold = hold_references(self._terms.update(x[: m.nq], x[m.nq :]), m.legs)
        t = context.get_time()
        key = (t, id(hold))
        if self._cache_key != key:
            self._cache = self._planner.evaluate(t, hold).port_vectors()
            self._cache_key = key
        return self._cache
