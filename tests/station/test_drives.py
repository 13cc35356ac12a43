"""The simulated drives' speed-dependent torque limit (alma/station/sim/drives.py): the maths of
`drive_torque`, and in the sim station a joint driven at full torque that stays at its speed
limit instead of spinning up."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from alma.station.sim.drives import drive_torque

DT = 1e-3


@settings(max_examples=300, deadline=None)
@given(
    st.floats(-60.0, 60.0),
    st.floats(-3.0, 3.0),
    st.floats(-3.0, 3.0),
    st.floats(0.01, 2000.0),
    st.floats(1.0, 80.0),
    st.floats(0.1, 20.0),
)
def test_the_next_step_stays_within_the_limit_or_brakes_at_full_torque(
    tau, qd, qd_next, inv_inertia, tau_max, v_lim
):
    args = [np.array([x]) for x in (tau, qd, qd_next, inv_inertia)]
    out = float(drive_torque(*args, DT, np.array([tau_max]), np.array([v_lim]))[0])
    if abs(qd_next) <= v_lim:  # within the limit: the command passes, bit for bit
        assert out == tau
        return
    after = qd_next + DT * inv_inertia * (out - tau)  # the speed with the drives' torque
    # within the limit, or the brake saturated at τ_max against the motion
    assert abs(after) <= v_lim * (1 + 1e-9) + 1e-9 or abs(out) == pytest.approx(tau_max)
    saturated = float(np.clip(tau, -tau_max, tau_max))
    ahead = qd_next + DT * inv_inertia * (saturated - tau)
    assert np.sign(ahead) * (out - saturated) <= 1e-12  # only ever a brake on the saturated τ
    assert abs(out) <= tau_max + 1e-12


def test_a_joint_at_full_torque_stays_at_its_speed_limit():
    """The sim station with every arm joint commanded +τ_max (the legs limp, the robot sinks):
    without the drive model the arm's joints reach 1.3–36x their limits within 1 ms (the wrist
    30 rad/s); with it, after the first 10 ms (from rest, below the knee, nothing is braked: the wrist is kicked to
    30 rad/s in the first step and braked back at full torque over the next few) no
    joint exceeds v_lim by more than 10 % over the 0.24 s before the body lands (the brake
    holds them at v_lim; as the limp robot sinks, a ripple of up to 8 % sets in: the free-floating
    prediction is not the robot on its feet), and they do reach it."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from alma.scenario import load_scenario
    from alma.station import ports
    from alma.station.sim.station import make_sim_station

    scenario = load_scenario("wbc_stand")
    station = make_sim_station(scenario)
    m = station.model
    tau = np.zeros(m.n_joints)
    arm = [m.actuator_index[j] for j in m.arm_joints]
    tau[arm] = m.effort_limit[[m.joint_names.index(j) for j in m.arm_joints]]
    b = DiagramBuilder()
    st_ = b.AddSystem(station.diagram)
    src = b.AddSystem(ConstantVectorSource(tau))
    b.Connect(src.get_output_port(), st_.GetInputPort(ports.ACTUATION))
    diagram = b.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    peak = np.zeros(len(m.arm_joints))
    v_idx = m.nq + np.array([m.v_start[j] for j in m.arm_joints])
    v_lim = m.v_limit[[m.joint_names.index(j) for j in m.arm_joints]]
    for k in range(1, 241):
        sim.AdvanceTo(0.001 * k)
        if k < 10:
            continue
        x = st_.GetOutputPort(ports.SIM_TRUE_STATE).Eval(st_.GetMyContextFromRoot(ctx))
        peak = np.maximum(peak, np.abs(x[v_idx]))
    assert np.all(peak <= 1.1 * v_lim), peak / v_lim
    assert np.all(peak >= 0.8 * v_lim), peak / v_lim  # and they did get there


def _robot_and_box(weld_at=None):
    """The robot and payload_human's 3.3 kg box: free, or welded to the gripper's body."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    from alma.robot.model import RobotModel, add_robot
    from alma.scenario import resolve_model_file

    plant = MultibodyPlant(1e-3)
    robot, urdf = add_robot(plant)
    box = plant.get_body(
        plant.GetBodyIndices(Parser(plant).AddModels(str(resolve_model_file("box.sdf")))[0])[0]
    )
    model = None
    if weld_at is not None:
        A, X_AB = weld_at
        plant.WeldFrames(plant.GetBodyByName(A, robot).body_frame(), box.body_frame(), X_AB)
    plant.Finalize()
    model = RobotModel.from_plant(plant, robot, urdf)
    return plant, robot, model, box


def test_a_held_box_is_in_the_brakes_dynamics_as_if_welded():
    """The brake's prediction with payload_human's box held by the gripper (a weld constraint,
    `carried`) has the M and τ_g of the robot with the box welded to the gripper, exactly; a box
    away from where the weld holds it is not carried."""
    from pydrake.math import RigidTransform, RollPitchYaw

    from alma.station.sim.drives import DriveLimits

    plant, robot, model, box = _robot_and_box()
    drives = DriveLimits(model, 1e-3, plant, robot, carried=[box])
    A = plant.GetFrameByName(model.gripper_frame, robot).body()
    ctx = drives._scratch
    rng = np.random.default_rng(4)
    q = model.q_nominal.copy()
    q[model.joint_q_indices] += rng.uniform(-0.3, 0.3, model.n_joints)
    plant.SetPositions(ctx, robot, q)
    X_AB = RigidTransform(RollPitchYaw(0.3, -0.2, 0.5), [0.1, -0.02, 0.05])
    X_WB = A.EvalPoseInWorld(ctx) @ X_AB
    M0 = plant.CalcMassMatrix(ctx)[np.ix_(drives._rv, drives._rv)]
    g0 = plant.CalcGravityGeneralizedForces(ctx)[drives._rv]
    M, g = drives._add_carried(M0, g0, X_WB, box, A, X_AB)

    welded, wrobot, _, _ = _robot_and_box((A.name(), X_AB))
    wctx = welded.CreateDefaultContext()
    welded.SetPositions(wctx, wrobot, q)
    assert np.allclose(M, welded.CalcMassMatrix(wctx), rtol=1e-9, atol=1e-9)
    assert np.allclose(g, welded.CalcGravityGeneralizedForces(wctx), rtol=1e-9, atol=1e-9)
    away = RigidTransform([0.0, 0.0, 0.01]) @ X_WB  # 1 cm off: released
    M1, g1 = drives._add_carried(M0, g0, away, box, A, X_AB)
    assert np.array_equal(M1, M0) and np.array_equal(g1, g0)
