"""Early touchdown detection core (alma/planning/touchdown.py): the foot-force momentum observer,
the evidence rule and its confirmation, and the core's use of it (schedule switched to stance)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from alma.estimation.limb_observer import LimbForceObserver
from alma.planning.config import EarlyTouchdown
from alma.planning.touchdown import TouchdownDetector, touchdown_evidence


# ------------------------------------------------------------------ observer
def _robot_terms(robot):
    from alma.control.terms import DynamicsTerms

    plant, _, model = robot
    q = model.q_nominal.copy()
    u = np.zeros(model.nv)
    u[model.v_start[model.leg_joints["LF"][1]]] = 0.7  # moving joints: Coriolis terms in h
    u[3:6] = [0.2, -0.1, 0.05]
    return model, DynamicsTerms(plant, model).update(q, u)


def _leg_rows(model):
    return {leg: [model.v_start[j] for j in model.leg_joints[leg]] for leg in model.legs}


def test_observer_recovers_each_foot_force_from_its_leg_rows(robot):
    """Forces on all four feet at once (and a wrench on the gripper): each leg's joint rows hold
    its own foot's force only, so every estimate converges to the force applied on that foot."""
    model, t = _robot_terms(robot)
    rng = np.random.default_rng(3)
    lam = {leg: rng.uniform([-20, -20, 0], [20, 20, 200]) for leg in model.legs}
    w_G = rng.uniform(-10, 10, 6)
    tau_u = np.zeros(model.nv)
    for j in model.joint_names:
        tau_u[model.v_start[j]] = rng.uniform(-20, 20)
    ext = sum(t.J_feet[leg].T @ lam[leg] for leg in model.legs) + t.J_G.T @ w_G
    udot = np.linalg.solve(t.M, tau_u + ext - t.h)  # M u' + h = S^T tau + J^T lambda
    dt = 0.0025
    for gain, ticks, tol in ((1.0 / dt, 2, 1e-6), (100.0, 120, 1e-3)):
        obs = LimbForceObserver(_leg_rows(model), gain)
        u = t.u.copy()
        for k in range(ticks):  # the same (q, M, h) each tick: a consistent discrete trajectory
            obs.update(k * dt, t.M, t.h, u, tau_u)
            u = u + dt * udot
        for leg in model.legs:
            np.testing.assert_allclose(
                obs.force(leg, t.J_feet[leg]), lam[leg], rtol=tol, atol=tol * 200
            )
    # the first-order filter: after one tick at a = K_O dt = 0.25, a quarter of the step
    obs = LimbForceObserver(_leg_rows(model), 100.0)
    obs.update(0.0, t.M, t.h, t.u, tau_u)
    assert not np.any(obs.force("LF", t.J_feet["LF"]))
    obs.update(dt, t.M, t.h, t.u + dt * udot, tau_u)
    np.testing.assert_allclose(
        obs.force("LF", t.J_feet["LF"]), 0.25 * lam["LF"], rtol=1e-6, atol=1e-6
    )
    obs.reset()
    assert not obs.running and not np.any(obs.r["LF"])
    with pytest.raises(ValueError, match="gain"):
        LimbForceObserver(_leg_rows(model), 0.0)


def test_observer_is_zero_for_a_free_swing(robot):
    """No contact: the leg's own inertia and gravity are in M and h, nothing is left over."""
    model, t = _robot_terms(robot)
    tau_u = np.zeros(model.nv)
    tau_u[[model.v_start[j] for j in model.joint_names]] = 5.0
    obs = LimbForceObserver(_leg_rows(model), 100.0)
    udot = np.linalg.solve(t.M, tau_u - t.h)
    for k in range(40):
        obs.update(k * 0.0025, t.M, t.h, t.u + k * 0.0025 * udot, tau_u)
    for leg in model.legs:
        assert np.linalg.norm(obs.force(leg, t.J_feet[leg])) < 1e-6


# ------------------------------------------------------------------ evidence rule
P = EarlyTouchdown()
# phase, remaining, height above ground, above reference, vz - vz_ref, fz: a foot on a 4 cm step
ON_STEP = dict(phase=0.75, remaining=0.08, height=0.04, above_ref=0.002, vz_error=0.75, fz=80.0)


def _ev(**kw):
    return touchdown_evidence(P, **{**ON_STEP, **kw})


def test_evidence_needs_force_and_a_stalled_foot_in_the_gated_window():
    assert _ev()
    assert not _ev(fz=30.0)  # below the force threshold
    assert not _ev(vz_error=0.1)  # still following its descending reference: force noise
    assert not _ev(phase=0.4)  # before the apex: the foot is still unloading after lift-off
    assert not _ev(remaining=0.02)  # the schedule's own touchdown is due: not "early"
    assert not _ev(remaining=math.inf) and not _ev(vz_error=math.nan) and not _ev(fz=math.nan)
    # without torque measurements: kinematics alone, near the ground or held above the reference
    assert not _ev(fz=None)  # 4 cm up, 2 mm above the reference: no evidence
    assert _ev(fz=None, height=0.005) and _ev(fz=None, above_ref=0.015)
    assert not _ev(fz=None, height=0.005, vz_error=0.0)


def test_detector_confirms_over_consecutive_ticks_and_resets():
    det = TouchdownDetector(P, ("LF", "RF"))
    args = {**ON_STEP, "position": (0.9, 0.2, 0.04)}
    assert det.check(1.0, "LF", **args) is None  # first tick of evidence
    ev = det.check(1.0025, "LF", **args)
    assert ev is not None and ev.leg == "LF" and ev.source == "force" and ev.time == 1.0025
    assert ev.remaining == 0.08 and ev.force == 80.0 and ev.position == (0.9, 0.2, 0.04)
    det.check(2.0, "RF", **args)
    det.check(2.0025, "RF", **{**args, "fz": 10.0})  # the streak is broken
    assert det.check(2.005, "RF", **args) is None
    det.reset("RF")
    assert det.check(2.0075, "RF", **args) is None
    kin = det.check(2.01, "RF", **{**args, "fz": None, "height": 0.004})  # 2nd tick of evidence
    assert kin is not None and kin.source == "kinematics" and math.isnan(kin.force)
    off = TouchdownDetector(EarlyTouchdown(enabled=False), ("LF",))
    assert all(off.check(k, "LF", **args) is None for k in range(5))
    for bad, match in (
        (EarlyTouchdown(confirm_ticks=0), "confirm_ticks"),
        (EarlyTouchdown(min_phase=1.5), "min_phase"),
        (EarlyTouchdown(force_threshold=-1.0), "force_threshold"),
    ):
        with pytest.raises(ValueError, match=match):
            TouchdownDetector(bad, ("LF",))
