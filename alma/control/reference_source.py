"""`ScriptedReferences`: a LeafSystem that plays a scenario's `ReferencePlan` to the WBC ports.

At initialization it captures the "hold" references from the estimated state (COM, base
height and orientation, feet, gripper pose); every output is then hold + the plan's offsets
at the context time, computed once per time and hold in a Drake cache entry (its value lives
in the Context: two Contexts of one diagram never share it).
"""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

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
        # The references depend on the time and the hold alone once it is captured: the cache
        # is not invalidated by every plant step's new state (only the output, a copy, is).
        self._refs_cache = self.DeclareCacheEntry(
            "references",
            ValueProducer(allocate=lambda: AbstractValue.Make({}), calc=self._calc_refs),
            {self.time_ticket(), self.discrete_state_ticket(self._hold)},
        )
        state_ticket = self.input_port_ticket(self._state_port.get_index())
        for name, size in PORT_SIZES.items():
            self.DeclareVectorOutputPort(
                name,
                size,
                lambda context, out, name=name: out.SetFromVector(self._refs(context)[name]),
                prerequisites_of_calc={self._refs_cache.ticket(), state_ticket},
            )

    def _capture(self, context, state):
        state.get_mutable_vector(self._hold).SetFromVector(pack(self._measured_hold(context)))

    def _measured_hold(self, context):
        x = self._state_port.Eval(context)
        m = self._model
        return hold_references(self._terms.update(x[: m.nq], x[m.nq :]), m.legs)

    def _refs(self, context) -> dict:
        if context.get_discrete_state(self._hold).get_value()[0] < 0.5:
            # Before (or during) initialization, e.g. evaluated by another system's
            # initialization event: the same hold references the capture will store, from the
            # state as it is now (not cached: the cache does not follow the state).
            hold = self._measured_hold(context)
            return self._planner.evaluate(context.get_time(), hold).port_vectors()
        return self._refs_cache.Eval(context)

    def _calc_refs(self, context, value) -> None:
        hold = unpack(context.get_discrete_state(self._hold).get_value())
        value.set_value(self._planner.evaluate(context.get_time(), hold).port_vectors())
