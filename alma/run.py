"""Running a scenario: build, simulate, and write the replay, diagram and metrics."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

from pydrake.geometry import Meshcat
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from alma.common.realtime import freeze_heap
from alma.diagram import build
from alma.metrics.cop import cop_metrics
from alma.metrics.estimator import estimator_metrics, estimator_status_metrics
from alma.metrics.locomotion import compute_locomotion_metrics
from alma.metrics.manipulation import compute_manipulation_metrics
from alma.metrics.state import compute_metrics, estimate_error_metrics
from alma.metrics.wbc import compute_wbc_metrics
from alma.planning.reach_governor import governor_metrics
from alma.scenario import Scenario, ScenarioBuildError
from alma.station.lcm.loop import run_lcm
from alma.viz.diagram_export import write_diagram
from alma.viz.replay import frame_robot, write_replay


@dataclass
class RunOptions:
    duration: float | None = None  # overrides the scenario's
    meshcat: object | None = None  # a live Meshcat to show the run in
    realtime: bool = False
    record: Path | None = None  # replay HTML path
    metrics: Path | None = None  # metrics JSON path
    diagram_dir: Path | None = None
    gamepad: bool = False  # base velocity and gait from the gamepad on the Meshcat page


@dataclass
class RunResult:
    metrics: dict
    outputs: dict[str, str] = field(default_factory=dict)
    built: object = None
    simulator: object = None
    meshcat: object = None


def run(scenario: Scenario, options: RunOptions | None = None) -> RunResult:
    options = options or RunOptions()
    meshcat = options.meshcat
    if meshcat is None and options.record is not None:
        meshcat = Meshcat()
    try:
        built = build(scenario, meshcat=meshcat, gamepad=options.gamepad)
    except (ValueError, TypeError, KeyError, IndexError, RuntimeError) as e:
        raise ScenarioBuildError(e) from e  # what the scenario asked for, refused while building
    simulator = Simulator(built.diagram)
    ApplySimulatorConfig(scenario.simulator, simulator)
    for monitor in built.monitors:  # sim-only grasps (engage on reach, slip on overload)
        monitor.attach(simulator)
    if options.realtime:
        simulator.set_target_realtime_rate(1.0)
    visualizer = built.station.visualizer
    if visualizer is not None:
        frame_robot(meshcat, scenario.outputs.camera_target, scenario.outputs.camera_position)
        if options.record is not None:
            visualizer.StartRecording(set_transforms_while_recording=options.meshcat is not None)
    duration = options.duration if options.duration is not None else scenario.duration
    context = simulator.get_mutable_context()
    lcm_metrics = {}
    if getattr(built.station, "is_lcm", False):  # the robot is over LCM: its messages clock the run
        wall, lcm_metrics = run_lcm(built, simulator, duration)
    else:
        try:
            simulator.Initialize()
        except RuntimeError as e:  # a scene the plant cannot start from (a payload 1 km away)
            raise ScenarioBuildError(e) from e
        freeze_heap()
        start = time.perf_counter()
        simulator.AdvanceTo(context.get_time() + duration)
        wall = time.perf_counter() - start

    torque_log = built.torque_log.FindLog(context)
    demand = built.demand_log.FindLog(context).data() if built.demand_log is not None else None
    # every metric is judged on the simulated truth whenever the simulator has it, not on the estimate
    judged = built.judged_state_log.FindLog(context)
    metrics = compute_metrics(
        built.station.model,
        judged.sample_times(),
        judged.data(),
        torque_log.data(),
        wall,
        scenario.fall_height_fraction,
        scenario.fall_tilt_rad,
        demand,
    )
    metrics["metrics_state"] = built.metrics_state
    if built.true_state_log is not None:  # the estimate's own error, apart from the judged metrics
        estimate = built.state_log.FindLog(context).data()
        metrics.update(estimate_error_metrics(built.station.model, judged.data(), estimate))
        if built.estimator_logs:  # the state estimator in the loop (`!Filter`)
            metrics.update(estimator_metrics(judged.data(), estimate))
            status = built.estimator_logs["status"].FindLog(context).data()
            metrics.update(estimator_status_metrics(status))
    if built.logs:
        metrics.update(compute_wbc_metrics(built, context))
    if scenario.locomotion is not None:
        metrics.update(compute_locomotion_metrics(scenario, judged.sample_times(), judged.data()))
        if "cop" in built.logs:
            metrics.update(cop_metrics(built, context))
        metrics.update(built.references.diagnostics(context))
        metrics.update(governor_metrics(built, context))
    if built.manipulation is not None:
        metrics.update(compute_manipulation_metrics(scenario, built, context))
    metrics.update(lcm_metrics)
    metrics["scenario"] = scenario.name
    outputs: dict[str, str] = {}
    if options.record is not None and visualizer is not None:
        visualizer.StopRecording()
        visualizer.PublishRecording()
        outputs["replay"] = str(write_replay(meshcat, options.record))
    if options.diagram_dir is not None:
        dot, svg = write_diagram(built.diagram, options.diagram_dir, scenario.name)
        outputs["diagram_dot"] = str(dot)
        if svg is not None:
            outputs["diagram_svg"] = str(svg)
    if options.metrics is not None:
        options.metrics.parent.mkdir(parents=True, exist_ok=True)
        options.metrics.write_text(json.dumps(metrics, indent=2) + "\n")
        outputs["metrics"] = str(options.metrics)
    return RunResult(metrics, outputs, built, simulator, meshcat)
