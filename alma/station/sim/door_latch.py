"""The door's latch (sim only): the leaf stays closed until the handle has turned past the unlock
angle (`DoorModel.unlock_angle_deg`).

SDFormat has no latch, and Drake's constraints cannot follow a state inside one simulation (a weld
is switched by `SetConstraintActiveStatus` only between `AdvanceTo` calls). So `DoorLatch` is a
LeafSystem that applies the latch as a stiff one-sided spring-damper on the hinge, through the
plant's `applied_generalized_force` input, while its latch state (discrete, in its Context) says
latched. With θ the hinge angle (0 closed, > 0 open) and φ the handle's angle:

    τ_hinge = min(0, −k_l θ − b_l θ̇)   if latched and θ > 0,   else 0

(k_l = `latch_stiffness`, b_l = `latch_damping`: it only ever pushes the leaf closed; the joint's
lower limit is the stop on the other side). Latched, the leaf yields τ/k_l: 36 N·m (40 N at the
handle) opens it by 0.1° at the default 2·10⁴ N·m/rad. Explicit in the plant's step (1 ms), it is
stable while √(k_l/I) Δt ≪ 2 (I ≈ 2.2–2.7 kg·m² for 0.9–1 m leaves: 0.1).

The latch state, updated every plant step from the plant's state:
- latched → unlatched when φ ≥ φ_unlock;
- unlatched → latched again when the handle is back (φ < φ_unlock) and the door closed
  (θ ≤ `RELATCH_RAD`): the bolt snaps into the strike plate.
A door with `latched: false` has no latch (today's spring-loaded door).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import BasicVector, LeafSystem

from alma.station.sim.door_model import DoorModel

RELATCH_RAD = math.radians(0.2)  # the closed door re-latches within this angle


class DoorLatch(LeafSystem):
    """Input `state` (the plant's); outputs `generalized_force` (the plant's nv, to its
    `applied_generalized_force`) and `latched` (one flag per door)."""

    def __init__(self, plant, doors: list[tuple[DoorModel, object, object]]):
        """`doors`: (model, hinge joint, handle joint) per latched door of `plant`."""
        super().__init__()
        self.set_name("door_latch")
        self._nq, self._nv = plant.num_positions(), plant.num_velocities()
        self._doors = [
            (
                m,
                hinge.position_start(),
                self._nq + hinge.velocity_start(),
                handle.position_start(),
                math.radians(m.unlock_angle_deg),
            )
            for m, hinge, handle in doors
        ]
        self._x = self.DeclareVectorInputPort("state", self._nq + self._nv)
        self._latched = self.DeclareDiscreteState(
            np.array([1.0 if m.latched else 0.0 for m, *_ in self._doors])
        )
        self.DeclarePeriodicDiscreteUpdateEvent(plant.time_step(), 0.0, self._update)
        self.DeclareVectorOutputPort("generalized_force", BasicVector(self._nv), self._force)
        self.DeclareVectorOutputPort(
            "latched",
            len(self._doors),
            lambda c, o: o.SetFromVector(c.get_discrete_state(self._latched).get_value()),
            prerequisites_of_calc={self.discrete_state_ticket(self._latched)},
        )

    def _update(self, context, state) -> None:
        x = self._x.Eval(context)
        latched = context.get_discrete_state(self._latched).get_value().copy()
        for k, (m, i_hinge, _, i_handle, unlock) in enumerate(self._doors):
            latched[k] = latch_next(bool(latched[k]), m.latched, x[i_handle], x[i_hinge], unlock)
        state.get_mutable_vector(self._latched).SetFromVector(latched)

    def _force(self, context, out) -> None:
        x = self._x.Eval(context)
        latched = context.get_discrete_state(self._latched).get_value()
        tau = np.zeros(self._nv)
        for k, (m, i_hinge, i_rate, _, _) in enumerate(self._doors):
            if latched[k] > 0.5:
                tau[i_rate - self._nq] = latch_torque(m, x[i_hinge], x[i_rate])
        out.SetFromVector(tau)


def latch_next(latched: bool, has_latch: bool, phi: float, theta: float, unlock: float) -> float:
    """The latch state after one step (1.0 latched, 0.0 free)."""
    if not has_latch:
        return 0.0
    if latched:
        return 0.0 if phi >= unlock else 1.0
    return 1.0 if phi < unlock and theta <= RELATCH_RAD else 0.0


def latch_torque(m: DoorModel, theta: float, theta_dot: float) -> float:
    """τ_hinge = min(0, −k_l θ − b_l θ̇) for θ > 0 (a latched leaf pushed open), else 0."""
    if theta <= 0:
        return 0.0
    return min(0.0, -m.latch_stiffness * theta - m.latch_damping * theta_dot)


def add_door_latches(builder, plant, scene_objects) -> DoorLatch | None:
    """A `DoorLatch` on the (finalized) `plant` for every scene object that is a door with a
    lever handle (joints `hinge` and `handle_hinge`), its `door:` numbers or the default
    `DoorModel` (the shipped `door.sdf`); None when there is none."""
    doors = []
    for obj in scene_objects:
        model = obj.door if obj.door is not None else DoorModel()
        for i in range(plant.num_model_instances()):
            instance = ModelInstanceIndex(i)
            name = plant.GetModelInstanceName(instance)
            if not (obj.name and name.split("::")[0] == obj.name):
                continue
            if plant.HasJointNamed("hinge", instance) and plant.HasJointNamed(
                "handle_hinge", instance
            ):
                hinge = plant.GetJointByName("hinge", instance)
                handle = plant.GetJointByName("handle_hinge", instance)
                doors.append((model, hinge, handle))
    if not doors:
        return None
    latch = builder.AddSystem(DoorLatch(plant, doors))
    builder.Connect(plant.get_state_output_port(), latch.GetInputPort("state"))
    builder.Connect(
        latch.GetOutputPort("generalized_force"),
        plant.get_applied_generalized_force_input_port(),
    )
    return latch
