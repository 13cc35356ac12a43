"""Early touchdown detection (Sec. III, swing legs) from what the controller measures (no Drake).

A swing foot that meets the ground before its planned touchdown (a step up, a bump, a body lower
than planned) is switched to stance in the gait schedule (`GaitSchedule.report_touchdown`), and
the planner re-plans the footholds and the COM on the new support. The evidence comes from the
robot's `estimated_state` and `measured_joint_torques` only -- never from the simulator's contact
results -- through two channels:

* **Foot force** (`alma.estimation.limb_observer.LimbForceObserver`): the generalized-momentum
  observer (De Luca's residual) on the rows of one leg's joints. With
  ``M u' + h = S^T tau + sum_i J_i^T lambda_i`` and every foot Jacobian zero outside the base and its
  own leg's joint columns, the rows of leg i's joints hold that foot's force alone,
  ``r_i = J_i,j^T lambda_i`` (J_i,j: 3 x 3, invertible away from a stretched knee). Discretised over
  the tick Delta t (Mu' ~ M_{k-1}(u_k - u_{k-1})/Delta t, M and h of the previous tick),
  ``r_k = (1 - a) r_{k-1} + a [M_{k-1}(u_k - u_{k-1})/Delta t + h_{k-1} - S^T tau_k]``,
  ``a = K_O Delta t``: a first-order low-pass of bandwidth K_O on the force the environment applies.
  A swing foot's estimate is ~0 (the leg's own inertia is in M and h); its vertical component
  rising past a threshold is contact.
* **Kinematics**: the foot *stalls* -- its measured vertical velocity exceeds its swing
  reference's by `stall_speed` (it stopped descending, or bounced) -- the corroboration a force
  estimate needs under sensor noise (the observer differentiates the measured velocities: with
  the robustness campaign's noise a free swing foot's estimate peaks near 100 N). Without torque
  measurements, a stalled foot within `height_tolerance` of the stance ground estimate or
  `track_tolerance` above its reference counts as contact by itself.

`TouchdownDetector` gates the evidence (`touchdown_evidence`): only in the descending part of the
swing (phase >= `min_phase`: right after lift-off the foot is still unloading and the estimate
lags), only with at least `min_remaining` s of the swing left (the schedule's own touchdown takes
the rest: on flat ground the unloaded foot meets the ground ~12 ms before the planned instant,
aimed at the loaded stance feet's height), and only after `confirm_ticks` consecutive ticks with
evidence. Parameters: `config.EarlyTouchdown`; `LocomotionCore._detect_touchdowns` feeds it and
reports to the schedule; `LocomotionPlanner` runs the observer on its inputs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from alma.planning.append_log import clone
from alma.planning.config import EarlyTouchdown
from alma.planning.swing import detect_touchdown


def touchdown_evidence(
    params: EarlyTouchdown,
    phase: float,
    remaining: float,
    height: float,
    above_ref: float,
    vz_error: float,
    fz: float | None,
) -> bool:
    """One tick's evidence that a swinging foot has touched down early.

    ``phase`` in [0, 1] of the swing, ``remaining`` [s] to its planned touchdown, ``height`` [m]
    of the foot's contact point above the stance ground estimate, ``above_ref`` [m] its height
    above its swing reference, ``vz_error`` [m/s] its vertical velocity minus the reference's,
    ``fz`` [N] the estimated upward force on it (None: no torque measurement).

    True iff the gates hold (phase >= min_phase, remaining >= min_remaining), the foot has
    *stalled* (vz_error >= stall_speed: it stopped following its descending reference, or
    bounced), and there is contact: fz >= force_threshold, or -- without a force estimate --
    the foot within height_tolerance of the stance ground or track_tolerance above its reference.
    """
    if not (math.isfinite(remaining) and remaining >= params.min_remaining):
        return False
    if not (math.isfinite(vz_error) and vz_error >= params.stall_speed):
        return False
    if fz is not None:
        return detect_touchdown(
            phase, False, fz, min_phase=params.min_phase, force_threshold=params.force_threshold
        )
    kinematic = bool(
        (math.isfinite(height) and height <= params.height_tolerance)
        or (math.isfinite(above_ref) and above_ref >= params.track_tolerance)
    )
    return detect_touchdown(phase, kinematic, None, min_phase=params.min_phase)


@dataclass
class EarlyTouchdownEvent:
    time: float
    leg: str
    remaining: float  # s before the planned touchdown
    height: float  # m above the stance ground
    force: float  # N, estimated vertical force (nan: not measured)
    source: str  # "force" | "kinematics"
    position: tuple = ()  # (x, y, z) of the foot's contact point (world) when detected


class TouchdownDetector:
    """Confirms `touchdown_evidence` over `confirm_ticks` consecutive ticks, per leg; `reset(leg)`
    at every lift-off and touchdown. `check` returns an event when the leg is to be switched
    to stance now (the caller reports it to the schedule), else None."""

    def __init__(self, params: EarlyTouchdown, legs):
        if params.confirm_ticks < 1:
            raise ValueError(
                f"early_touchdown.confirm_ticks must be >= 1, got {params.confirm_ticks}"
            )
        for key in (
            "min_remaining",
            "force_threshold",
            "stall_speed",
            "height_tolerance",
            "track_tolerance",
            "observer_gain",
        ):
            v = getattr(params, key)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"early_touchdown.{key} must be finite and >= 0, got {v}")
        if not 0.0 <= params.min_phase <= 1.0:
            raise ValueError(f"early_touchdown.min_phase must be in [0, 1], got {params.min_phase}")
        self.params = params
        self._count = {leg: 0 for leg in legs}

    def __deepcopy__(self, memo):  # (params shared; the per-leg counts are the state)
        new = clone(self)
        new._count = dict(self._count)
        return new

    def reset(self, leg: str) -> None:
        self._count[leg] = 0

    def check(
        self,
        t: float,
        leg: str,
        phase: float,
        remaining: float,
        height: float,
        above_ref: float,
        vz_error: float,
        fz: float | None,
        position=(),
    ) -> EarlyTouchdownEvent | None:
        """Feed one tick of a swinging leg (`touchdown_evidence`'s arguments; `position`, the
        foot's, is only recorded in the event)."""
        if not self.params.enabled or not touchdown_evidence(
            self.params, phase, remaining, height, above_ref, vz_error, fz
        ):
            self._count[leg] = 0
            return None
        self._count[leg] += 1
        if self._count[leg] < self.params.confirm_ticks:
            return None
        self._count[leg] = 0
        return EarlyTouchdownEvent(
            float(t),
            leg,
            float(remaining),
            float(height),
            math.nan if fz is None else float(fz),
            "kinematics" if fz is None else "force",
            tuple(float(x) for x in position),
        )
