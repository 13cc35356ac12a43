"""The locomotion planner's parameters and small types, from its scenario block (`Locomotion`):
the gaits with their per-gait overrides (validated), the COM planner's parameters, the command
(`Command`: base velocity in the base-yaw frame and a gait by name) and the nominal stance the
planner captures at its first step (`Nominal`)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from alma.planning.com_planner import ComPlannerParams
from alma.planning.config import Locomotion, resolve_gait_parameters
from alma.planning.gait import standard_gaits


@dataclass
class Command:
    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0
    gait: str = ""


@dataclass
class Nominal:
    """Captured at the first step: what the planner holds and references against."""

    com_height: float  # whole-body COM above the ground
    base_height: float
    hip_offsets_B: dict  # leg -> (x, y) of the nominal stance foot from the base, base-yaw frame
    X_BG: object  # gripper pose in the base frame
    yaw: float


def com_planner_params(config: Locomotion, height_mode: str) -> ComPlannerParams:
    """The COM planner's parameters: the locomotion config's, then its `com_planner` overrides."""
    params = ComPlannerParams(
        horizon=config.com_horizon,
        zmp_margin=config.zmp_margin,
        w_vel=config.com_velocity_weight,
        w_centroid=0.0,
        height_mode=height_mode,
        solver=config.solver,
    )
    known = {f.name: getattr(params, f.name) for f in dataclasses.fields(ComPlannerParams)}
    overrides = {}
    for key, value in config.com_planner.items():
        if key not in known or key in ("height_mode", "solver"):
            raise ValueError(
                f"locomotion.com_planner: unknown or not overridable parameter {key!r} "
                f"(known: {', '.join(k for k in known if k not in ('height_mode', 'solver'))})"
            )
        kind = type(known[key])
        if kind is int and float(value) != int(value):
            raise ValueError(f"locomotion.com_planner.{key}: needs an integer, got {value}")
        overrides[key] = kind(value)
    return dataclasses.replace(params, **overrides)


def gait_parameters(config: Locomotion, legs) -> dict:
    """{gait name: effective GaitParameters} (config overrides, gait defaults), validated."""
    names = standard_gaits(legs)
    unknown = sorted(set(config.gaits) - set(names))
    if unknown:
        raise ValueError(
            f"locomotion.gaits: unknown gait {unknown[0]!r} (known: {', '.join(names)})"
        )
    out = {name: resolve_gait_parameters(config, name) for name in names}
    for name, gp in out.items():
        for key in ("cycle_time", "duty_factor"):
            value = getattr(gp, key)
            if value is not None and not (value > 0.0 and (key != "duty_factor" or value <= 1.0)):
                raise ValueError(
                    f"locomotion.gaits.{name}.{key}: must be > 0 (duty <= 1), got {value}"
                )
        if not (math.isfinite(gp.lead_in) and gp.lead_in >= 0.0):
            raise ValueError(f"locomotion.gaits.{name}.lead_in: must be >= 0, got {gp.lead_in}")
        for key in ("foothold_feedback_gain", "swing_liftoff_speed", "swing_touchdown_speed"):
            value = getattr(gp, key)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"locomotion.gaits.{name}.{key}: must be >= 0, got {value}")
    return out


def configured_gaits(params: dict, legs) -> dict:
    """The standard gaits with the per-gait cycle time / duty factor overrides."""
    cycle = {n: gp.cycle_time for n, gp in params.items() if gp.cycle_time is not None}
    duty = {n: gp.duty_factor for n, gp in params.items() if gp.duty_factor is not None}
    return standard_gaits(legs, cycle_time=cycle, duty_factor=duty)


def rot2(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def cross3(a, b) -> np.ndarray:
    """a × b of two 3-vectors: `np.cross`'s products and differences, bit for bit, without its
    general-shape overhead (~20 µs a call)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])
