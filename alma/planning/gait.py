"""Gait patterns (plain stdlib, no Drake); the stateful schedule is `gait_schedule.py`.

Conventions: a :class:`Gait` has cycle time ``T`` and per leg a *lift-off phase* ``o`` in [0, 1)
and duty factor ``d`` in (0, 1] (stance fraction); the leg swings on phases ``[o, o + 1 - d)``
(mod 1), ``d == 1`` never swings. Any number of legs, named by the caller. Contact states are
**right-continuous** (at a lift-off instant the leg already swings, at a touchdown it already
stands). Times are absolute floats [s]; instants closer than ``TIME_TOL`` are simultaneous.
Event times are recomputed from the integer cycle index (``t0 + (k + o) T``), so they never
drift however the schedule is stepped.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

TIME_TOL = 1e-9
QUADRUPED_LEGS = ("LF", "RF", "LH", "RH")
_POLYGON_BY_COUNT = {0: "none", 1: "point", 2: "line", 3: "triangle", 4: "quadrilateral"}


def support_type(n_stance: int) -> str:
    """Support polygon type from the number of legs in stance ('polygon' for more than 4)."""
    return _POLYGON_BY_COUNT.get(int(n_stance), "polygon")


def _wrap(x: float) -> float:
    y = float(x) % 1.0
    return 0.0 if y >= 1.0 else y


@dataclass(frozen=True)
class Gait:
    """Periodic gait: cycle time [s] and, per leg, lift-off phase in [0, 1) and duty factor."""

    name: str
    cycle_time: float
    legs: tuple[str, ...]
    liftoff_phase: tuple[float, ...]
    duty_factor: tuple[float, ...]

    def __post_init__(self):
        legs = tuple(str(leg) for leg in self.legs)
        lo = tuple(_wrap(x) for x in self.liftoff_phase)
        duty = tuple(float(x) for x in self.duty_factor)
        if not legs or len(set(legs)) != len(legs):
            raise ValueError(f"legs must be non-empty and unique, got {legs}")
        if len(lo) != len(legs) or len(duty) != len(legs):
            raise ValueError("liftoff_phase and duty_factor need one entry per leg")
        if not (math.isfinite(self.cycle_time) and self.cycle_time > 0.0):
            raise ValueError(f"cycle_time must be > 0, got {self.cycle_time}")
        if any(not (0.0 < d <= 1.0) for d in duty):
            raise ValueError(f"duty factors must be in (0, 1], got {duty}")
        for key, val in (
            ("legs", legs),
            ("liftoff_phase", lo),
            ("duty_factor", duty),
            ("cycle_time", float(self.cycle_time)),
        ):
            object.__setattr__(self, key, val)

    @classmethod
    def from_mapping(
        cls,
        name: str,
        cycle_time: float,
        liftoff: Mapping[str, float],
        duty: Mapping[str, float] | float,
    ) -> "Gait":
        """Build from {leg: lift-off phase} and {leg: duty} (or one duty for all legs)."""
        legs = tuple(liftoff)
        d = {leg: float(duty) for leg in legs} if isinstance(duty, (int, float)) else duty
        return cls(
            name, cycle_time, legs, tuple(liftoff[k] for k in legs), tuple(d[k] for k in legs)
        )

    @classmethod
    def from_touchdown(
        cls,
        name: str,
        cycle_time: float,
        legs: Sequence[str],
        touchdown_phase: Sequence[float],
        duty_factor: Sequence[float],
    ) -> "Gait":
        """Build from touchdown phases instead of lift-off phases (lift-off = td - (1 - d))."""
        lo = [td - (1.0 - d) for td, d in zip(touchdown_phase, duty_factor)]
        return cls(name, cycle_time, tuple(legs), tuple(lo), tuple(duty_factor))

    def liftoff(self, leg: str) -> float:
        """Lift-off phase of ``leg`` in [0, 1)."""
        return self.liftoff_phase[self.legs.index(leg)]

    def duty(self, leg: str) -> float:
        return self.duty_factor[self.legs.index(leg)]

    def touchdown(self, leg: str) -> float:
        """Touchdown phase of ``leg`` in [0, 1)."""
        return _wrap(self.liftoff(leg) + 1.0 - self.duty(leg))

    def swing_duration(self, leg: str) -> float:
        return (1.0 - self.duty(leg)) * self.cycle_time

    @property
    def is_static(self) -> bool:
        """True if no leg ever swings (``stand``)."""
        return all(d >= 1.0 for d in self.duty_factor)

    def in_stance(self, leg: str, phase: float) -> bool:
        """Nominal contact state of ``leg`` at cycle ``phase`` (right-continuous)."""
        d = self.duty(leg)
        return d >= 1.0 or _wrap(phase - self.liftoff(leg)) >= (1.0 - d) - 1e-12

    def stance_legs(self, phase: float) -> tuple[str, ...]:
        return tuple(leg for leg in self.legs if self.in_stance(leg, phase))

    def support_sequence(self) -> list[tuple[float, float, tuple[str, ...]]]:
        """One cycle as (phase_start, phase_end, stance legs), covering [0, 1), merged."""
        cuts = sorted(
            {0.0, 1.0}.union(
                *((self.liftoff(l), self.touchdown(l)) for l in self.legs if self.duty(l) < 1.0)
            )
        )
        out: list[tuple[float, float, tuple[str, ...]]] = []
        for a, b in zip(cuts[:-1], cuts[1:]):
            legs = self.stance_legs(0.5 * (a + b))
            if b - a <= 1e-12:
                continue
            if out and out[-1][2] == legs:
                out[-1] = (out[-1][0], b, legs)
            else:
                out.append((a, b, legs))
        return out

    def min_stance_legs(self) -> int:
        """Fewest legs simultaneously in stance over a cycle."""
        return min(len(s) for _, _, s in self.support_sequence())

    def has_flight_phase(self) -> bool:
        return self.min_stance_legs() == 0

    def with_cycle_time(self, cycle_time: float) -> "Gait":
        return replace(self, cycle_time=cycle_time)


# Default parameters (ANYmal-like, Bellicoso et al. RA-L 2018 ballpark): (cycle time [s], duty).
DEFAULT_GAIT_PARAMETERS: dict[str, tuple[float, float]] = {
    "stand": (1.0, 1.0),
    "static_walk": (2.0, 0.8),
    "trot": (0.8, 0.6),
    "pace": (0.8, 0.6),
    "running_trot": (0.6, 0.4),
    "pronk": (0.6, 0.6),
}
# Lift-off phases, positional (LF, RF, LH, RH).
STANDARD_LIFTOFF_PHASES: dict[str, tuple[float, float, float, float]] = {
    "stand": (0.0, 0.0, 0.0, 0.0),
    "static_walk": (0.25, 0.75, 0.0, 0.5),  # LH -> LF -> RH -> RF
    "trot": (0.0, 0.5, 0.5, 0.0),  # LF+RH, then RF+LH
    "pace": (0.0, 0.5, 0.0, 0.5),  # LF+LH, then RF+RH
    "running_trot": (0.0, 0.5, 0.5, 0.0),
    "pronk": (0.0, 0.0, 0.0, 0.0),
}


def standard_gaits(
    legs: Sequence[str] = QUADRUPED_LEGS,
    cycle_time: Mapping[str, float] | None = None,
    duty_factor: Mapping[str, float] | None = None,
) -> dict[str, Gait]:
    """The six standard quadruped gaits keyed by name (one duty factor for all legs).

    ``legs``: the caller's names for (left-front, right-front, left-hind, right-hind), in that
    order. ``cycle_time`` / ``duty_factor`` override :data:`DEFAULT_GAIT_PARAMETERS` per name.
    With the defaults: static_walk has 4-leg support for 0.05 cycle after every swing (>= 3 legs
    always); trot/pace have two 4-leg supports of 0.1 cycle (at 0.4, 0.9), no flight;
    running_trot has two flight phases of 0.1 cycle; pronk one flight of 0.4 cycle.
    """
    legs = tuple(legs)
    if len(legs) != 4:
        raise ValueError("standard_gaits expects 4 legs ordered (LF, RF, LH, RH)")
    cycle_time, duty_factor = dict(cycle_time or {}), dict(duty_factor or {})
    unknown = (set(cycle_time) | set(duty_factor)) - set(STANDARD_LIFTOFF_PHASES)
    if unknown:
        raise ValueError(f"unknown gait names {sorted(unknown)}")
    out = {}
    for name, lo in STANDARD_LIFTOFF_PHASES.items():
        t_def, d_def = DEFAULT_GAIT_PARAMETERS[name]
        d = duty_factor.get(name, d_def)
        out[name] = Gait(name, cycle_time.get(name, t_def), legs, lo, (d,) * 4)
    return out
