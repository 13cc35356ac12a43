"""GripperReference in closed loop: it drives the WBC's gripper ports (the other references
held by the WBC) on the simulated robot, which follows its ⊞-integrated twist command."""

from __future__ import annotations

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from alma.control.wbc_system import WholeBodyController
from alma.manipulation.gripper_reference import GripperReference
from alma.manipulation.pose_integration import pose_from_vector
from alma.scenario import load_scenario
from alma.station import ports
from alma.station.sim.station import make_sim_station


def test_wbc_follows_the_integrated_twist_command(robot):
    plant, _, model = robot
    scenario = load_scenario("wbc_stand")
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", make_sim_station(scenario).diagram)
    wbc = builder.AddSystem(WholeBodyController(scenario.controller))
    gripper = builder.AddSystem(GripperReference(scenario.controller.rate_hz, frame="I"))
    w = np.array([0.0, 0.0, 0.3, 0.06, -0.03, 0.04])  # [ω; v] in I
    twist = builder.AddSystem(ConstantVectorSource(w))
    state = station.GetOutputPort(ports.ESTIMATED_STATE)
    builder.Connect(state, wbc.GetInputPort("estimated_state"))
    builder.Connect(state, gripper.GetInputPort("estimated_state"))
    builder.Connect(twist.get_output_port(), gripper.GetInputPort("twist_command"))
    for name in ("gripper_ref", "gripper_mode", "gripper_wrench_ref"):
        builder.Connect(gripper.GetOutputPort(name), wbc.GetInputPort(name))
    builder.Connect(wbc.GetOutputPort("actuation"), station.GetInputPort(ports.ACTUATION))
    period = 1.0 / scenario.controller.rate_hz
    ref_log = LogVectorOutput(gripper.GetOutputPort("gripper_ref"), builder, period)
    state_log = LogVectorOutput(state, builder, period)
    simulator = Simulator(builder.Build())
    simulator.Initialize()
    simulator.AdvanceTo(1.5)
    context = simulator.get_context()
    refs, states = ref_log.FindLog(context).data(), state_log.FindLog(context).data()
    fk = plant.CreateDefaultContext()
    G = plant.GetFrameByName(model.gripper_frame)
    p_err, R_err = [], []
    for ref, x in zip(refs.T[40:], states.T[40:]):  # after 0.1 s (landing)
        plant.SetPositions(fk, x[: model.nq])
        X_WG, X_ref = G.CalcPoseInWorld(fk), pose_from_vector(ref[:7])
        p_err.append(np.linalg.norm(X_WG.translation() - X_ref.translation()))
        R_err.append(X_WG.rotation().inverse().multiply(X_ref.rotation()).ToAngleAxis().angle())
    travelled = np.linalg.norm(refs[:3, -1] - refs[:3, 0])
    assert travelled > 0.1  # 1.5 s at 7.8 cm/s
    np.testing.assert_allclose(refs[7:13, -1], w)
    # measured: 1.1 mm max, 0.2 mm RMS, 0.005 rad
    assert max(p_err) < 0.003 and np.sqrt(np.mean(np.square(p_err))) < 0.001
    assert max(R_err) < 0.02
