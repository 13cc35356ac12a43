"""The compiled core's model (Pinocchio, built from the URDF the plant loads) against the Drake
terms of the Python reference (`alma.control.terms.DynamicsTerms`), at random states, with the
same deliberately wrong link masses in both (`model_mass_error`): M, h, g, every contact and
task Jacobian with its J̇u, the shoulder point, the COM, its Jacobian and bias, to 1e-9."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from alma.control.native_model import native_model
from alma.control.terms import DynamicsTerms
from alma.control.wbc import model_mass_scales
from alma.control.wbc_config import Wbc
from alma.robot.model import load_robot_model

RTOL = 1e-9


@lru_cache(maxsize=8)
def models(mass_seed: int):
    """(Drake terms, native model) with the same mass errors (seed −1: the exact model)."""
    plant, _, model = load_robot_model()
    scales = (
        None
        if mass_seed < 0
        else model_mass_scales(plant, Wbc(model_mass_error=0.1, model_mass_seed=mass_seed))
    )
    return DynamicsTerms(plant, model, scales), native_model(model, scales)


def random_state(seed: int):
    _, _, model = load_robot_model()
    rng = np.random.default_rng(seed)
    q = model.q_nominal.copy()
    quat = rng.standard_normal(4)
    q[0:4] = quat / np.linalg.norm(quat)
    q[4:7] += rng.uniform(-1.0, 1.0, 3)
    q[7:] = (
        rng.uniform(model.q_lower, model.q_upper)
        if seed % 2
        else q[7:] + 0.3 * rng.standard_normal(18)
    )
    q[7:] = np.where(np.isfinite(q[7:]), q[7:], 0.0)
    u = rng.standard_normal(24) * rng.choice([0.1, 1.0, 5.0])
    return q, u


def close(a, b, what):
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(1.0, float(np.abs(a).max()))
    err = float(np.abs(a - b).max()) / scale
    assert err <= RTOL, f"{what}: relative error {err:.3g}"


@settings(max_examples=500, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from([-1, 0, 1, 2]))
def test_native_terms_match_drake(seed, mass_seed):
    drake, native = models(mass_seed)
    q, u = random_state(seed)
    t, n = drake.update(q, u), native.terms(q, u)
    for key in (
        "M",
        "h",
        "g",
        "J_com",
        "Jdu_com",
        "p_com",
        "v_com",
        "J_G",
        "Jdu_G",
        "V_WG",
        "p_WS",
        "J_feet_all",
        "Jdu_feet_all",
        "p_feet_all",
        "v_feet_all",
        "R_WB",
        "p_WB",
    ):
        close(getattr(t, key), n[key], key)
    close(t.X_WG.translation(), n["p_WG"], "p_WG")
    close(t.X_WG.rotation().matrix(), n["R_WG"], "R_WG")
    assert abs(t.mass - n["mass"]) <= RTOL * t.mass


def test_index_maps_come_from_the_names():
    """Pinocchio's tree order differs from Drake's (LF, LH, RF, RH): the maps, built from the
    joint names, say where each joint is."""
    _, _, model = load_robot_model()
    _, native = models(-1)
    assert sorted(native.pin_v) == list(range(6, 24)) and sorted(native.pin_q) == list(range(7, 25))
    assert [q - 1 for q in native.pin_q] == native.pin_v
    assert abs(native.mass - model.total_mass) < 1e-9


def test_mass_errors_scale_the_merged_links_exactly():
    """With every link scaled, M and h scale with it; Pinocchio merges fixed-joint links."""
    plant, _, model = load_robot_model()
    scales = {b: 1.5 for b in model_mass_scales(plant, Wbc(model_mass_error=0.1))}
    native = native_model(model, scales)
    exact = native_model(model)
    q, u = random_state(3)
    a, b = exact.terms(q, u), native.terms(q, u)
    close(1.5 * a["M"], b["M"], "M")
    close(1.5 * a["h"], b["h"], "h")
    assert abs(b["mass"] - 1.5 * model.total_mass) < 1e-9
