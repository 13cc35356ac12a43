"""Bad input at the compiled core's boundary: a wrong dtype, a wrong shape or a non-finite value
where none is allowed raises a Python exception naming the argument — never a crash or an
out-of-bounds read. (A non-finite *state*, reference or measured torque is the tick's own
business: the fallback or the last command, as in the Python reference.)"""

from __future__ import annotations

import numpy as np
import pytest

from alma.control.hqp import Task
from alma.control.native import REFS_SIZE, NativeWholeBodyControl, pack_references
from alma.control.native_hqp import solve_native
from alma.control.native_model import native_model
from alma.control.references import hold_references
from alma.control.terms import DynamicsTerms
from alma.control.wbc_config import Wbc
from alma.robot.model import load_robot_model


@pytest.fixture(scope="module")
def setup():
    plant, _, model = load_robot_model()
    core = NativeWholeBodyControl(plant, model, Wbc())
    q, u = model.q_nominal.copy(), np.zeros(model.nv)
    refs = pack_references(hold_references(DynamicsTerms(plant, model).update(q, u), model.legs))
    return core, model, q, u, refs


def call(core, q, u, refs, tau=None, now=0.0, memory=None):
    return core.core.step(q, u, refs, tau, now, core.initial_memory() if memory is None else memory)


@pytest.mark.parametrize("arg", ["q", "u", "refs", "tau_measured", "memory"])
@pytest.mark.parametrize("bad", ["int", "float32", "short", "2d", "list", "strided"])
def test_bad_arrays_raise_naming_the_argument(setup, arg, bad):
    core, model, q, u, refs = setup
    args = {
        "q": q,
        "u": u,
        "refs": refs,
        "tau_measured": np.zeros(model.n_joints),
        "memory": core.initial_memory(),
    }
    x = args[arg]
    args[arg] = {
        "int": x.astype(np.int64),
        "float32": x.astype(np.float32),
        "short": x[:-1],
        "2d": x.reshape(1, -1),
        "list": list(x),
        "strided": np.repeat(x, 2)[::2],
    }[bad]
    with pytest.raises((TypeError, ValueError), match=f"'{arg}'"):
        core.core.step(
            args["q"], args["u"], args["refs"], args["tau_measured"], 0.0, args["memory"]
        )


def test_non_finite_memory_raises(setup):
    core, _, q, u, refs = setup
    m = core.initial_memory()
    m[3] = np.nan
    with pytest.raises(ValueError, match="'memory'.*non-finite"):
        call(core, q, u, refs, memory=m)


def test_non_finite_state_references_and_torques_follow_the_reference(setup):
    core, model, q, u, refs = setup
    bad_q = q.copy()
    bad_q[2] = np.inf
    out = call(core, bad_q, u, refs)
    assert (
        out[1] == 2
        and out[2] == "non-finite estimated state"
        and np.all(out[0][: model.n_joints] == 0.0)
    )
    bad_r = refs.copy()
    bad_r[30] = np.nan  # a swing foot's reference with every foot in stance: no task reads it
    assert call(core, q, u, bad_r)[1] == 0
    bad_r = refs.copy()
    bad_r[14] = np.nan  # the torso height
    out = call(core, q, u, bad_r)
    assert out[1] == 2 and "torso_height" in out[2]
    tau = np.full(model.n_joints, np.nan)  # measured torques: the last command stands in
    assert call(core, q, u, refs, tau=tau)[1] == 0
    assert np.all(np.isfinite(call(core, q, u, refs, tau=tau)[0]))


def test_model_and_hqp_boundaries():
    _, _, model = load_robot_model()
    m = native_model(model)
    with pytest.raises(ValueError, match="'q'"):
        m.terms(np.zeros(24), np.zeros(24))
    q = model.q_nominal.copy()
    q[0] = np.nan
    with pytest.raises(ValueError, match="'q'.*non-finite"):
        m.terms(q, np.zeros(24))
    with pytest.raises(TypeError, match="'u'"):
        m.terms(model.q_nominal, np.zeros(24, dtype=np.float32))
    from alma import _native

    A = np.eye(2)
    with pytest.raises(ValueError, match="level 0 .*A"):
        _native.hqp_solve(
            [
                (
                    "t",
                    np.full((2, 2), np.nan),
                    np.zeros(2),
                    np.zeros((0, 2)),
                    np.zeros(0),
                    None,
                    None,
                )
            ],
            2,
        )
    with pytest.raises(ValueError, match="level 0 .*b"):
        _native.hqp_solve([("t", A, np.zeros(3), np.zeros((0, 2)), np.zeros(0), None, None)], 2)
    with pytest.raises(ValueError, match="level 0 .*A"):
        _native.hqp_solve(
            [("t", np.eye(3), np.zeros(3), np.zeros((0, 2)), np.zeros(0), None, None)], 2
        )
    with pytest.raises(ValueError, match="'bad'.*non-finite"):  # (the Python Task's own check)
        solve_native([[Task("bad", A=[[np.nan, 0.0]], b=[0.0])]], 2)


def test_unknown_tasks_and_bad_gains():
    plant, _, model = load_robot_model()
    with pytest.raises(ValueError, match="unknown task"):
        NativeWholeBodyControl(plant, model, Wbc(levels=[["eom", "nonsense"]]))
    cfg = Wbc()
    cfg.gains["com_xy"].kp = [1.0, 2.0, 3.0]  # 3 gains for a 2-row task
    core = NativeWholeBodyControl(plant, model, cfg)
    q, u = model.q_nominal.copy(), np.zeros(model.nv)
    refs = pack_references(hold_references(DynamicsTerms(plant, model).update(q, u), model.legs))
    out = core.core.step(q, u, refs, None, 0.0, core.initial_memory())
    assert out[1] == 2 and "a gain has 3 values for a task of 2 rows" in out[2]
    assert REFS_SIZE == refs.shape[0]
