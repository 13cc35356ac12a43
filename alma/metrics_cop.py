"""The physical ZMP of a locomotion run beside the planned one (evaluation only).

The planner's own check (`zmp_violations`) evaluates the *planned* ZMP against the planner's
*planned* support polygons. Here the simulator's truth is compared with the plan: the centre of
pressure p_CoP of the feet's contact forces (`station.measure.CenterOfPressureMeter`, from the
sim-only contact results; on flat ground the CoP is the physical ZMP) against

* the planned ZMP of the COM reference the WBC was given, p_ZMP = p_xy − (p_z − z_c) p̈_xy /
  (p̈_z + g), z_c the CoP's own height (the ground under the feet): `cop_zmp_rms_error_m`,
  `cop_zmp_max_error_m`;
* the planned support polygon at that instant (the hull of the planned stance legs' contact
  points from `swing_feet_ref`, a segment for two legs): `cop_support_max_violation_m` (how far
  outside it the CoP ever was) and `cop_support_violations` (samples more than
  `COP_SUPPORT_TOL` outside).

Samples count from `settle_s`, where the feet carry at least half the robot's weight and the
plan is not in flight (p̈_z + g > g / 2 and a planned stance leg); `cop_samples` says how many.
Around a planned lift-off or touchdown the real feet leave and meet the ground a few ms apart
from the plan (a landing foot's impact moves the CoP by decimetres for a tick): the samples
whose loaded feet (≥ `LOADED_FRACTION` of the weight) are not the planned stance legs are
counted in `cop_contact_mismatch_fraction` and left out of the comparisons above.
"""

from __future__ import annotations

import math

import numpy as np

from alma.control.references import Trajectory3
from alma.planning.com_geometry import convex_hull
from alma.planning.zmp import clearance
from alma.station.measure import CopSample

GRAVITY = 9.81
COP_SUPPORT_TOL = (
    0.01  # m: the foot spheres roll (r = 31 mm), the contact moves under a tilted foot
)
LOADED_FRACTION = 0.02  # of the robot's weight: a foot carrying less is not in stance


def outside_support(points: list, q) -> float:
    """Distance of q outside the support of 1..4 contact points (x, y) (0 inside)."""
    hull = convex_hull(points)
    if len(hull) >= 3:
        return max(0.0, -clearance(hull, q))
    if len(hull) == 2:
        (ax, ay), (bx, by) = hull
        ux, uy = bx - ax, by - ay
        s = min(max(((q[0] - ax) * ux + (q[1] - ay) * uy) / (ux * ux + uy * uy), 0.0), 1.0)
        return math.hypot(q[0] - ax - s * ux, q[1] - ay - s * uy)
    return math.hypot(q[0] - hull[0][0], q[1] - hull[0][1])


def cop_metrics(built, context, settle_s: float = 1.0) -> dict:
    logs = built.logs
    data = {
        k: logs[k].FindLog(context) for k in ("cop", "com_ref", "contact_state", "swing_feet_ref")
    }
    t = data["cop"].sample_times()
    cop, com, contact, feet = (
        data[k].data() for k in ("cop", "com_ref", "contact_state", "swing_feet_ref")
    )
    n = min(cop.shape[1], com.shape[1], contact.shape[1], feet.shape[1])
    weight = built.station.model.total_mass * GRAVITY
    legs = range(len(built.station.model.legs))
    e_zmp, outside, mismatched = [], [], 0
    for k in range(n):
        c = CopSample.from_vector(cop[:, k])
        ref = Trajectory3.from_vector(com[:, k])
        stance = [i for i in legs if contact[i, k] > 0.5]
        f_z = ref.a[2] + GRAVITY
        if t[k] < settle_s or c.normal_force < 0.5 * weight or f_z < 0.5 * GRAVITY or not stance:
            continue
        if stance != [i for i in legs if c.foot_forces[i] >= LOADED_FRACTION * weight]:
            mismatched += 1
            continue
        zmp = ref.p[:2] - (ref.p[2] - c.z) * ref.a[:2] / f_z
        e_zmp.append(math.hypot(c.x - zmp[0], c.y - zmp[1]))
        outside.append(
            outside_support(
                [(float(feet[9 * i, k]), float(feet[9 * i + 1, k])) for i in stance], (c.x, c.y)
            )
        )
    e_zmp, outside = np.array(e_zmp), np.array(outside)
    samples = e_zmp.size + mismatched
    return {
        "cop_samples": int(samples),
        "cop_contact_mismatch_fraction": mismatched / samples if samples else 0.0,
        "cop_zmp_rms_error_m": float(np.sqrt(np.mean(e_zmp**2))) if e_zmp.size else 0.0,
        "cop_zmp_max_error_m": float(e_zmp.max(initial=0.0)),
        "cop_support_max_violation_m": float(outside.max(initial=0.0)),
        "cop_support_violations": int(np.count_nonzero(outside > COP_SUPPORT_TOL)),
    }
