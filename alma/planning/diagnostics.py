"""`PlannerDiagnostics`: what the locomotion planner counts over a run (COM solves and failures,
foothold failures, the planned ZMP's checks, early touchdowns); `summary()` is the run's
metrics, out on the `LocomotionPlanner`'s `diagnostics` port."""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from alma.planning.append_log import AppendLog, clone


@dataclass
class PlannerDiagnostics:
    com_solves: int = 0
    com_failures: int = 0
    com_infeasible: int = 0
    foothold_failures: int = 0
    last_com_solve_s: float = 0.0
    footholds: dict = field(default_factory=dict)  # leg -> (2,) planned
    polygons: list = field(default_factory=list)  # upcoming support polygons (phases)
    com_solve_times: AppendLog = field(default_factory=AppendLog)  # [s] each solve's wall time
    # The planned ZMP checked at every constraint sample after t_now of every plan (the sample
    # at t_now is fixed by the measured state): samples farther than ZMP_TOL outside their
    # (margin-eroded) support polygon, the number of samples checked, the worst distance.
    zmp_samples: int = 0
    zmp_violations: int = 0
    zmp_max_violation_m: float = -math.inf
    # Swings ended early by contact evidence (`touchdown.py`): `touchdown.EarlyTouchdownEvent`s.
    early_touchdowns: AppendLog = field(default_factory=AppendLog)

    def __deepcopy__(self, memo):
        """Counters and replaced values shared; the logs' copies are O(1) (`AppendLog`)."""
        new = clone(self)
        new.com_solve_times = copy.copy(self.com_solve_times)
        new.early_touchdowns = copy.copy(self.early_touchdowns)
        return new

    def summary(self) -> dict:
        times = np.fromiter(self.com_solve_times, float, len(self.com_solve_times)) * 1e3
        return {
            "com_plan_solves": self.com_solves,
            "com_plan_failures": self.com_failures,
            "com_plan_infeasible": self.com_infeasible,
            "foothold_failures": self.foothold_failures,
            "com_plan_solve_ms_median": float(np.median(times)) if times.size else 0.0,
            "zmp_samples_checked": self.zmp_samples,
            "zmp_violations": self.zmp_violations,
            "zmp_max_violation_m": float(self.zmp_max_violation_m) if self.zmp_samples else 0.0,
            "early_touchdowns": len(self.early_touchdowns),
            "early_touchdown_events": [dataclasses.asdict(e) for e in self.early_touchdowns],
        }
