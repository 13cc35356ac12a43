"""Meshcat overlays of the locomotion plan: planned footholds, the current support polygon,
the planned COM path and its ZMP (Sec. III).

Live (a Meshcat given to `alma run --meshcat`): everything is redrawn at `rate_hz`. In a
recorded replay the markers (footholds, planned COM, ZMP) are animated frame by frame; the
polygon and path lines show their last state.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Rgba, Sphere
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

ROOT = "/locomotion_plan"
FOOTHOLD_RGBA = Rgba(0.95, 0.55, 0.1, 0.9)
COM_RGBA = Rgba(0.2, 0.4, 0.95, 0.9)
ZMP_RGBA = Rgba(0.85, 0.1, 0.1, 0.9)


class LocomotionOverlay(LeafSystem):
    def __init__(self, meshcat, planner, visualizer=None, rate_hz: float = 20.0):
        super().__init__()
        self.set_name("locomotion_overlay")
        self._meshcat, self._visualizer = meshcat, visualizer
        self._foot_radius = planner.model.foot_radius
        # The planner's runtime (`LocomotionPlanner`'s `runtime` output: its Context state).
        self._runtime = self.DeclareAbstractInputPort(
            "planner_runtime", planner.GetOutputPort("runtime").Allocate()
        )
        for leg in planner.model.legs:
            meshcat.SetObject(f"{ROOT}/footholds/{leg}", Sphere(0.025), FOOTHOLD_RGBA)
        meshcat.SetObject(f"{ROOT}/com", Sphere(0.03), COM_RGBA)
        meshcat.SetObject(f"{ROOT}/zmp", Sphere(0.02), ZMP_RGBA)
        self.DeclarePeriodicPublishEvent(1.0 / rate_hz, 0.0, self._publish)

    def _set(self, path: str, p, t: float) -> None:
        X = RigidTransform(np.asarray(p, float))
        self._meshcat.SetTransform(path, X, t)
        if self._visualizer is not None:
            rec = self._visualizer.get_mutable_recording()
            rec.SetTransform(rec.frame(t), path, X)

    def _publish(self, context):
        core = self._runtime.Eval(context)
        if core.plan is None or core.nominal is None:
            return
        t = context.get_time()
        ground = core.ground - self._foot_radius
        for leg, p in core.footholds.items():
            self._set(f"{ROOT}/footholds/{leg}", [p[0], p[1], ground], t)
        self._set(f"{ROOT}/com", core.plan.position(t), t)
        zmp = core.plan.zmp(t)
        self._set(f"{ROOT}/zmp", [zmp[0], zmp[1], ground], t)
        ts = np.linspace(t, core.plan.end_time, 30)
        path = np.array([core.plan.position(x) for x in ts]).T
        self._meshcat.SetLine(f"{ROOT}/com_path", path, 2.0, COM_RGBA)
        stance = [leg for leg in core.legs if core.schedule.in_stance(leg)]
        if len(stance) >= 2:
            pts = np.array([core.stance_points[leg] for leg in stance])
            c = pts[:, :2].mean(axis=0)
            order = np.argsort(np.arctan2(pts[:, 1] - c[1], pts[:, 0] - c[0]))
            loop = np.vstack([pts[order], pts[order][:1]]).T
            loop[2] = ground + 0.002
            self._meshcat.SetLine(f"{ROOT}/support_polygon", loop, 3.0, ZMP_RGBA)
