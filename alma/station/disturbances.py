"""Scripted disturbances (sim only): pushes on robot bodies through the station's
`sim_applied_spatial_force` input."""

from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem


@dataclass
class Push:
    """A constant force (N, world frame) on a body's origin during [t, t + duration]."""

    t: float = 0.0
    duration: float = 0.1
    force: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    body: str = "base"


class PushGenerator(LeafSystem):
    def __init__(self, plant, pushes: list[Push]):
        super().__init__()
        self.set_name("push_generator")
        self._pushes = []
        for i, p in enumerate(pushes):
            if len(p.force) != 3 or not np.all(np.isfinite(p.force)) or not p.duration > 0:
                raise ValueError(f"pushes[{i}]: needs a finite 3-D force and a duration > 0")
            self._pushes.append(
                (
                    p.t,
                    p.t + p.duration,
                    np.asarray(p.force, float),
                    plant.GetBodyByName(p.body).index(),
                )
            )
        self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc,
            prerequisites_of_calc={self.time_ticket()},
        )

    def active(self, t: float) -> list[tuple]:
        return [p for p in self._pushes if p[0] <= t < p[1]]

    def _calc(self, context, output):
        forces = []
        for _, _, f, body in self.active(context.get_time()):
            F = ExternallyAppliedSpatialForce()
            F.body_index = body
            F.p_BoBq_B = np.zeros(3)
            F.F_Bq_W = SpatialForce(np.zeros(3), f)
            forces.append(F)
        output.set_value(forces)
