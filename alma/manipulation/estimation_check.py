"""How well `ContactForceEstimator` recovers the contact forces, against the simulator's truth.

Two closed-loop sims of the robot standing, each with a `ContactForceEstimator` on the station's
`estimated_state` and `measured_joint_torques` (never on sim-only ports):

- `applied`: joint PD (the `stand` scenario) with a known wrench applied to the gripper at G
  through `sim_applied_spatial_force` from `t_on` on; truth = that wrench and the feet's point
  contact forces (`sim_contact_results`);
- `handle`: the `gripper_wrench` scenario (WBC, gripper welded to a fixed handle, commanded
  wrenches); truth = the handle weld's reaction (`GraspWrenchMeter`) and the feet's contacts.

    .venv/bin/python -m alma.manipulation.estimation_check [--rate 400] [--gain 50]

prints the errors (N) per case; the tests (`tests/manipulation/test_contact_estimation.py`)
assert them.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

from alma.manipulation.contact_estimation import ContactForceEstimator
from alma.manipulation.ground_truth import FootContactForceMeter
from alma.scenario import load_scenario
from alma.station import ports
from alma.station.sim import make_sim_station

# λ_G = [moment; force] (W) applied on the gripper at G in the `applied` case.
APPLIED_WRENCH = np.array([1.5, -1.0, 2.0, 20.0, -12.0, -15.0])


class GripperWrenchSource(LeafSystem):
    """A constant wrench [moment; force] (W) on the gripper at G from t_on on (sim only)."""

    def __init__(self, plant, model, instance, wrench, t_on: float):
        super().__init__()
        frame = plant.GetFrameByName(model.gripper_frame, instance)
        self._body = frame.body().index()
        self._p_BG = frame.GetFixedPoseInBodyFrame().translation()
        self._wrench, self._t_on = np.asarray(wrench, float), t_on
        self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc,
            prerequisites_of_calc={self.time_ticket()},
        )

    def _calc(self, context, out):
        if context.get_time() < self._t_on:
            out.set_value([])
            return
        F = ExternallyAppliedSpatialForce()
        F.body_index, F.p_BoBq_B = self._body, self._p_BG
        F.F_Bq_W = SpatialForce(self._wrench[:3], self._wrench[3:])
        out.set_value([F])


@dataclass
class CheckResult:
    t: np.ndarray  # sample times (the estimator's ticks)
    estimated: np.ndarray  # (18, n) λ̂
    truth: np.ndarray  # (18, n) λ
    alpha: float  # the observer's K_O Δt
    window: tuple[float, float]  # the evaluation window
    steps: tuple[float, ...]  # times the true forces step (commanded or applied wrench changes)

    def lagged_truth(self) -> np.ndarray:
        """The truth through the observer's own first-order lag, y_k = (1 − α) y_{k−1} + α λ_k
        (ṙ = K_O (J_cᵀλ − r) with J_c slowly varying): what a perfect model would estimate."""
        y = np.zeros_like(self.truth)
        for k in range(1, self.truth.shape[1]):
            y[:, k] = (1 - self.alpha) * y[:, k - 1] + self.alpha * self.truth[:, k]
        return y

    def errors(self, steady_after_s: float = 0.15) -> dict[str, float]:
        """Errors over the window, N (moments N·m): `lag_*` against `lagged_truth` at all times;
        `steady_*` against the raw truth, more than `steady_after_s` after any step."""
        t = self.t
        sel = (t >= self.window[0]) & (t <= self.window[1])
        steady = sel.copy()
        for ts in self.steps:
            steady &= ~((t >= ts) & (t < ts + steady_after_s))
        out = {}
        for name, ref, mask in (("lag", self.lagged_truth(), sel), ("steady", self.truth, steady)):
            e = (self.estimated - ref)[:, mask]
            feet = np.linalg.norm(e[:12].reshape(4, 3, -1), axis=1)
            out[f"{name}_gripper_force_max_N"] = float(np.linalg.norm(e[15:18], axis=0).max())
            out[f"{name}_gripper_moment_max_Nm"] = float(np.linalg.norm(e[12:15], axis=0).max())
            out[f"{name}_foot_force_max_N"] = float(feet.max())
            out[f"{name}_foot_force_rms_N"] = float(np.sqrt(np.mean(feet**2)))
        out["truth_gripper_force_max_N"] = float(
            np.linalg.norm(self.truth[15:18, sel], axis=0).max()
        )
        out["truth_foot_force_mean_N"] = float(
            np.linalg.norm(self.truth[:12, sel].reshape(4, 3, -1), axis=1).mean()
        )
        return out


def _handle_meter(plant, name: str):
    """`GraspWrenchMeter` on the world weld of the scene object `name` (its first body)."""
    from pydrake.multibody.tree import ModelInstanceIndex

    from alma.station.measure import GraspWrenchMeter

    names = [
        plant.GetModelInstanceName(ModelInstanceIndex(i))
        for i in range(plant.num_model_instances())
    ]
    instance = plant.GetModelInstanceByName(next(n for n in names if n.startswith(f"{name}::")))
    body = plant.get_body(plant.GetBodyIndices(instance)[0])
    joint = next(
        plant.get_joint(j)
        for j in plant.GetJointIndices(instance)
        if plant.get_joint(j).child_body().index() == body.index()
    )
    return GraspWrenchMeter(plant, joint, body.default_mass())


def _log(builder, port, period):
    return LogVectorOutput(port, builder, period)


def run_check(
    case: str, duration: float, rate_hz: float = 400.0, gain: float = 50.0, settle_s: float = 0.3
) -> CheckResult:
    """Simulates `case` ("applied" | "handle") for `duration` s; errors evaluated from `settle_s` on
    (after the robot has landed and the observer has converged from r = 0)."""
    from alma.diagram import make_controller

    if case not in ("applied", "handle"):
        raise ValueError(f"case must be 'applied' or 'handle', got {case!r}")
    scenario = load_scenario("stand" if case == "applied" else "gripper_wrench")
    builder = DiagramBuilder()
    station = make_sim_station(scenario)
    builder.AddNamedSystem("station", station.diagram)
    plant, model = station.plant, station.model
    controller = builder.AddSystem(make_controller(scenario, model))
    state = station.diagram.GetOutputPort(ports.ESTIMATED_STATE)
    builder.Connect(state, controller.GetInputPort("estimated_state"))
    builder.Connect(
        controller.GetOutputPort("actuation"), station.diagram.GetInputPort(ports.ACTUATION)
    )
    estimator = builder.AddSystem(ContactForceEstimator(rate_hz, gain))
    builder.Connect(state, estimator.GetInputPort("estimated_state"))
    builder.Connect(
        station.diagram.GetOutputPort(ports.MEASURED_JOINT_TORQUES),
        estimator.GetInputPort("measured_joint_torques"),
    )
    feet = builder.AddSystem(FootContactForceMeter(plant, model, station.robot))
    builder.Connect(
        station.diagram.GetOutputPort(ports.SIM_CONTACT_RESULTS),
        feet.GetInputPort("contact_results"),
    )
    period = 1.0 / rate_hz
    gripper_truth = None
    if case == "applied":
        t_on = settle_s / 2
        source = builder.AddSystem(
            GripperWrenchSource(plant, model, station.robot, APPLIED_WRENCH, t_on)
        )
        builder.Connect(
            source.GetOutputPort("spatial_forces"),
            station.diagram.GetInputPort(ports.SIM_APPLIED_SPATIAL_FORCE),
        )
    else:
        from alma.control.reference_source import ScriptedReferences
        from alma.control.references import PORT_SIZES

        references = builder.AddSystem(ScriptedReferences(scenario.references))
        builder.Connect(state, references.GetInputPort("estimated_state"))
        for name in PORT_SIZES:
            builder.Connect(references.GetOutputPort(name), controller.GetInputPort(name))
        meter = builder.AddSystem(_handle_meter(plant, scenario.scene_objects[0].name))
        builder.Connect(
            station.diagram.GetOutputPort(ports.SIM_REACTION_FORCES),
            meter.GetInputPort("reaction_forces"),
        )
        builder.Connect(
            station.diagram.GetOutputPort(ports.SIM_BODY_POSES), meter.GetInputPort("body_poses")
        )
        gripper_truth = _log(builder, meter.GetOutputPort("wrench"), period)
    est_log = _log(builder, estimator.GetOutputPort("contact_forces"), period)
    feet_log = _log(builder, feet.GetOutputPort("foot_forces"), period)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.Initialize()
    simulator.AdvanceTo(duration)
    context = simulator.get_context()
    est = est_log.FindLog(context)
    t, n = est.sample_times(), est.data().shape[1]
    truth = np.zeros((18, n))
    truth[:12] = feet_log.FindLog(context).data()[:, :n]
    if case == "applied":
        truth[12:, t >= t_on] = APPLIED_WRENCH[:, None]
    else:
        truth[12:] = gripper_truth.FindLog(context).data()[:, :n]
    steps = (
        (t_on,) if case == "applied" else tuple(ph.t for ph in scenario.references.gripper_phases)
    )
    return CheckResult(t, est.data(), truth, gain / rate_hz, (settle_s, duration), steps)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=400.0, help="estimator rate, Hz")
    parser.add_argument("--gain", type=float, default=50.0, help="observer bandwidth K_O, 1/s")
    parser.add_argument(
        "--duration", type=float, default=None, help="s (default: 1.5 applied, 8 handle)"
    )
    args = parser.parse_args(argv)
    print(f"estimator at {args.rate:g} Hz, K_O = {args.gain:g} 1/s")
    for case, duration in (("applied", 1.5), ("handle", 8.0)):
        result = run_check(case, args.duration or duration, args.rate, args.gain)
        print(case, {k: round(v, 3) for k, v in result.errors().items()})


if __name__ == "__main__":
    main()
