"""The reach limit of the base (issue 17 item 4): the numpy core of `ReachGovernor`.

Workspace model. The gripper is held in I at the reference pose (p_IG, R_IG). The Jaco2's last
three axes meet at the wrist centre, so the wrist centre

    r_IW = p_IG + R_IG p_GW           (p_GW: the wrist centre in the gripper frame G)

is fixed in I while the pose is held, whatever the wrist does. Joints 2 and 3 (shoulder and
elbow pitch) then place W: the arm holds the pose while the distance from the shoulder pivot S
(joint 2's origin, fixed in the base frame B at s_B) to W lies in

    d_in ≤ |r_IS − r_IW| ≤ d_out,     d_out = L − margin,  d_in = inner_reach + margin,

with L = |S J3| + |J3 W| the arm stretched at the elbow (the outer bound) and `inner_reach` the
folded elbow (its joint range, and the base's own bulk in the way). The arm works in front of
its shoulder (it is mounted at the base's front, facing forward): W also stays d_in ahead of S
along the base's heading e, (r_IW − r_IS)·e ≥ d_in, so the base never walks past the held pose
(which would swing the arm round over the base). Near either bound the arm is
near a singularity and its joints, within the Jaco2's 0.63/0.84 rad/s, cannot keep up with the
trot's sway: the margin keeps them in the comfortable part.

Prediction. The commanded base velocity v (base-yaw frame, rotated to I by the base yaw ψ) and
yaw rate ω move S over the horizon T by

    b = T (R_z(ψ) v + ω e_z × (r_IS − r_IB)).

The command is scaled by the largest s in [0, 1] that keeps the predicted distance |a + s b|,
a = r_IS − r_IW, inside the band (and −(a + s b)·e ≥ d_in), where the band is widened to contain |a| when S already lies
outside it (then only motion that does not take S farther out is let through). As S nears a
bound, s ~ (bound − |a|)/|b|: the base's speed towards the bound falls as (bound − |a|)/T, and the
base comes to rest at the bound, approaching it with time constant T.

Smoothing (`step`): s may fall at once (a safety limit) and rises at most `1/rise_time` per
second, so a scale that flickers with the trot's sway does not make the command chatter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from alma.common.layouts import REACH_GOVERNOR_STATE as STATE

LIMITED_BELOW = 1.0 - 1e-6  # s below this counts as limited


@dataclass(frozen=True)
class ArmReach:
    """The arm's geometry of the workspace model (module docstring), in metres."""

    s_B: np.ndarray  # the shoulder pivot S in B
    w_G: np.ndarray  # the wrist centre W in G (p_GW)
    reach: float  # L = |S J3| + |J3 W|


def wrist_centre(p_IG: np.ndarray, R_IG: np.ndarray, w_G: np.ndarray) -> np.ndarray:
    """r_IW = p_IG + R_IG p_GW."""
    return np.asarray(p_IG, float) + np.asarray(R_IG, float) @ np.asarray(w_G, float)


def shoulder_displacement(
    command: np.ndarray, yaw: float, r_BS_I: np.ndarray, horizon: float
) -> np.ndarray:
    """b = T (R_z(ψ) [vx, vy, 0] + ω e_z × r_BS): S's motion over the horizon (I)."""
    vx, vy, w = (float(c) for c in command)
    c, s = math.cos(yaw), math.sin(yaw)
    v = np.array([c * vx - s * vy, s * vx + c * vy, 0.0])
    spin = w * np.array([-r_BS_I[1], r_BS_I[0], 0.0])
    return horizon * (v + spin)


def _roots(a: np.ndarray, b: np.ndarray, radius: float) -> tuple[float, float] | None:
    """The roots s1 ≤ s2 of |a + s b|² = radius², None if there are none (or b = 0)."""
    bb = float(b @ b)
    if bb <= 0.0:
        return None
    ab = float(a @ b)
    disc = ab * ab - bb * (float(a @ a) - radius * radius)
    if disc < 0.0:
        return None
    r = math.sqrt(disc)
    return (-ab - r) / bb, (-ab + r) / bb


def band_scale(a: np.ndarray, b: np.ndarray, inner: float, outer: float) -> float:
    """The largest s in [0, 1] with min(inner, |a|) ≤ |a + σ b| ≤ max(outer, |a|) for every σ in
    [0, s] (module docstring). `inner` ≤ `outer`, both ≥ 0."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d, ab, bb = float(np.linalg.norm(a)), float(a @ b), float(b @ b)
    if bb <= 0.0:
        return 1.0
    s = 1.0
    # on a bound (S outside the band: the bound is |a|): |a + σ b|² − |a|² = σ (σ bb + 2 ab)
    if d >= outer:  # only motion with ab < 0 stays within |a|, up to σ = −2 ab / bb
        s = min(s, max(-2.0 * ab / bb, 0.0))
    else:  # |a + σ b| ≤ outer between the roots, around σ = 0
        s = min(s, max(_roots(a, b, outer)[1], 0.0))
    if d <= inner:  # any motion with ab < 0 enters |a + σ b| < |a| at once
        s = s if ab >= -1e-12 * d * math.sqrt(bb) else 0.0  # (tangential: it leaves |a|)
    else:
        inn = _roots(a, b, inner)
        if inn is not None and inn[1] > 0.0:  # |a + σ b| < inner between the roots
            s = min(s, max(inn[0], 0.0))
    return float(min(max(s, 0.0), 1.0))


def ahead_scale(a: np.ndarray, b: np.ndarray, e: np.ndarray, ahead: float) -> float:
    """The largest s in [0, 1] with −(a + σ b)·e ≥ min(ahead, −a·e) for every σ in [0, s]: W
    stays `ahead` in front of S along the base's heading e (module docstring)."""
    f0, rate = -float(np.dot(a, e)), float(np.dot(b, e))  # f(σ) = f0 − σ rate
    if rate <= 0.0:
        return 1.0
    return float(min(max((f0 - min(ahead, f0)) / rate, 0.0), 1.0))


@dataclass(frozen=True)
class GovernorParams:
    """`ReachLimit` resolved on the arm (`config.ReachLimit`)."""

    arm: ArmReach
    margin: float
    inner_reach: float
    horizon: float
    rise_time: float

    @property
    def outer(self) -> float:
        return self.arm.reach - self.margin

    @property
    def inner(self) -> float:
        return self.inner_reach + self.margin


def initial_state() -> np.ndarray:
    x = np.zeros(STATE.size)
    x[STATE["scale"]] = 1.0
    x[STATE["first_limited_s"]] = -1.0
    return x


def step(
    state: np.ndarray,
    params: GovernorParams,
    t: float,
    dt: float,
    command: np.ndarray,
    r_IB: np.ndarray,
    R_IB: np.ndarray,
    p_IG: np.ndarray,
    R_IG: np.ndarray,
    active: bool = True,
) -> np.ndarray:
    """The next state: the command scaled by s (module docstring), with the diagnostics.

    `active` False (the gripper is not held in I) passes the command through. A non-finite input
    stops the base (command 0) and counts a rejected tick."""
    out = np.array(state, float)
    view = STATE.view(out)
    view["limit_outer"][0], view["limit_inner"][0] = params.outer, params.inner
    inputs = (command, r_IB, R_IB, p_IG, R_IG)
    if not all(np.all(np.isfinite(np.asarray(x, float))) for x in inputs):
        view["command"][:] = 0.0
        view["rejected_ticks"][0] += 1
        return out
    command = np.asarray(command, float)
    r_BS = np.asarray(R_IB, float) @ params.arm.s_B
    a = np.asarray(r_IB, float) + r_BS - wrist_centre(p_IG, R_IG, params.arm.w_G)
    view["distance"][0] = np.linalg.norm(a)
    target = 1.0
    if active:
        yaw = math.atan2(R_IB[1][0], R_IB[0][0])
        b = shoulder_displacement(command, yaw, r_BS, params.horizon)
        heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        target = min(
            band_scale(a, b, params.inner, params.outer),
            ahead_scale(a, b, heading, params.inner),
        )
    rise = dt / params.rise_time if params.rise_time > 0.0 else 1.0
    s = min(target, float(view["scale"][0]) + rise)
    view["scale"][0] = s
    view["command"][:] = s * command
    if s < LIMITED_BELOW and np.any(command != 0.0):
        if view["first_limited_s"][0] < 0.0:
            view["first_limited_s"][0] = t
        view["limited_time_s"][0] += dt
    return out


def summary(t: np.ndarray, log: np.ndarray) -> dict:
    """The run's metrics from the logged state (columns = ticks): `reach_limited_s` (the first
    time the base was slowed, None if never), `reach_limited_time_s`, `reach_min_scale` and
    `reach_outer_clearance_min_m`, `reach_inner_clearance_min_m` (closest |SW| came to the band's
    bounds; negative: beyond)."""
    v = STATE.view(log[:, log[STATE["limit_outer"]][0] > 0.0])  # (updated ticks only)
    first = float(v["first_limited_s"][0, -1])
    return {
        "reach_limited_s": first if first >= 0.0 else None,
        "reach_limited_time_s": float(v["limited_time_s"][0, -1]),
        "reach_min_scale": float(v["scale"][0].min()),
        "reach_outer_clearance_min_m": float(np.min(v["limit_outer"][0] - v["distance"][0])),
        "reach_inner_clearance_min_m": float(np.min(v["distance"][0] - v["limit_inner"][0])),
        "reach_rejected_ticks": int(v["rejected_ticks"][0, -1]),
    }
