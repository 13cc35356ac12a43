"""The state estimator alone on a recorded closed-loop run (issue 15, phase 1).

    python -m experiments.estimator_replay [--scenario trot] [--duration 20] [--seed 0] [--out out/estimator]
                                           [--reuse] [--ground-sink-rate 0.004]
                                           [--ground-compliance 6.2e-5 --ground-settling-time 0.25]

1. **Record.** The scenario runs closed loop with the true state in the loop (the controllers
   still read the plant's state in this phase). The sim station gets the IMU and encoders of
   `alma/station/sim/imu_sensors.py` (Xsens MTi-100 error model) beside its plant, and every 400 Hz
   tick logs the raw IMU sample, the encoders, the measured joint torques, the planner's contact
   schedule and the true state, each as a discrete reader at the tick sees it. Until the station
   exports `measured_imu` itself (phase 2), a context manager adds the sensors through the
   station's sensing hook (`add_sensing`).
2. **Replay.** The recording goes through `StateEstimator` tick by tick. The caller's share is
   computed here as a LeafSystem would: the leg kinematics in the base frame from the encoders
   (foot sphere centres, their translational and rotational Jacobians w.r.t. the leg joints, on
   the robot-alone plant with the base at the origin), and the foot normal forces from the
   momentum observer (`LimbForceObserver`) on the encoders and the estimator's previous estimate
   of the base velocity, one tick late as in a diagram.
3. **Measure** against the true state: velocity RMS error, roll/pitch RMS, height RMS,
   horizontal drift per distance travelled, yaw drift, and the estimator's cost per update
   (printed; never asserted). Writes SCENARIO_recording.npz, SCENARIO_metrics.json and
   SCENARIO_estimate.png (estimated against true velocity and position) under --out.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from pydrake.systems.primitives import LogVectorOutput, ZeroOrderHold

from alma.control.terms import DynamicsTerms
from alma.estimation.estimator_layout import STATUS, EstimatorConfig, EstimatorInputs
from alma.estimation.leg_kinematics import LegKinematics
from alma.estimation.limb_observer import LimbForceObserver
from alma.estimation.state_estimator import StateEstimator
from alma.metrics.estimator import estimator_metrics
from alma.robot.model import load_robot_model
from alma.robot.sensor_models import EncoderSpec, ImuSpec
from alma.station.sim import imu_sensors

RATE_HZ = 400.0
OBSERVER_GAIN = (
    50.0  # 1/s, the momentum observer's bandwidth (the planner's early-touchdown observer's order)
)


@dataclass
class Recording:
    t: np.ndarray  # (n,)
    imu: np.ndarray  # (n, 6) [f_S; ω_S]
    q_j: np.ndarray  # (n, 18) encoders
    qd_j: np.ndarray  # (n, 18)
    tau: np.ndarray  # (n, 18) measured joint torques (actuator order)
    schedule: np.ndarray  # (n, 4) the planner's contact flags (feet)
    true_state: np.ndarray  # (n, 49) [q; v] of the simulated robot

    def save(self, path: Path) -> Path:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, **self.__dict__)
        return path

    @classmethod
    def load(cls, path: Path) -> Recording:
        with np.load(path) as z:
            return cls(**{k: z[k] for k in cls.__dataclass_fields__})


@contextlib.contextmanager
def station_sensors(imu: ImuSpec, encoders: EncoderSpec, seed: int, loggers: dict):
    """While active, every sim station built gets the IMU and encoders, and `loggers` their
    400 Hz logs (plus the true state and measured torques)."""
    import alma.station.sim.station as sim

    original = sim.add_sensing
    _, _, model = load_robot_model()

    def with_sensors(
        builder, plant, robot, sensing, controller_rate_hz, drives_model=None, carried=()
    ):
        actuation, state, torques = original(
            builder, plant, robot, sensing, controller_rate_hz, drives_model, carried
        )
        ports = imu_sensors.add_imu_sensors(builder, plant, robot, model, imu, encoders, seed)
        named = {
            "imu": ports[imu_sensors.MEASURED_IMU],
            "q_j": ports[imu_sensors.MEASURED_JOINT_POSITIONS],
            "qd_j": ports[imu_sensors.MEASURED_JOINT_VELOCITIES],
            "tau": torques,
            "true_state": plant.get_state_output_port(robot),
        }
        for name, port in named.items():  # what a discrete reader at t_k sees: sampled, then logged
            zoh = builder.AddNamedSystem(
                f"record_{name}", ZeroOrderHold(1.0 / RATE_HZ, port.size())
            )
            builder.Connect(port, zoh.get_input_port())
            loggers[name] = LogVectorOutput(zoh.get_output_port(), builder, 1.0 / RATE_HZ)
        return actuation, state, torques

    sim.add_sensing = with_sensors
    try:
        yield
    finally:
        sim.add_sensing = original


def record(
    scenario: str = "trot",
    duration: float | None = None,
    imu: ImuSpec | None = None,
    encoders: EncoderSpec | None = None,
    seed: int = 0,
) -> tuple[Recording, dict]:
    """Runs `scenario` closed loop (true state in the loop) with the sensors; (recording, metrics)."""
    from alma.run import RunOptions, run
    from alma.scenario import TrueState, load_scenario

    loggers: dict = {}
    s = load_scenario(scenario)
    s.estimation = TrueState()  # (the sensors are this recording's own, on the true-state loop)
    with station_sensors(imu or ImuSpec(), encoders or EncoderSpec(), seed, loggers):
        result = run(s, RunOptions(duration=duration))
    ctx = result.simulator.get_context()
    logs = {k: v.FindLog(ctx) for k, v in loggers.items()}
    sched = result.built.logs["contact_state"].FindLog(ctx)
    n = min(min(log.data().shape[1] for log in logs.values()), sched.data().shape[1])
    data = {k: log.data()[:, :n].T.copy() for k, log in logs.items()}
    # What a discrete reader sees at t_k: a log publishes at the end of the step to t_k, before the
    # updates at t_k, so a hold's log at t_{k+1} shows what it sampled at t_k, and the planner's
    # log at t_k the output a reader at t_k gets.
    rec = Recording(
        t=logs["imu"].sample_times()[: n - 1].copy(),
        schedule=sched.data()[:4, : n - 1].T.copy(),
        **{k: v[1:n] for k, v in data.items()},
    )
    return rec, result.metrics


def make_estimator(config: EstimatorConfig | None = None) -> tuple[StateEstimator, LegKinematics]:
    plant, instance, model = load_robot_model()
    X_BS = imu_sensors.base_to_imu(plant, instance, model.base_body)
    kin = LegKinematics()
    config = config or EstimatorConfig()
    if config.robot_weight == 0.0:
        config = replace(config, robot_weight=model.total_mass * 9.81)
    est = StateEstimator(
        config,
        X_BS.rotation().matrix(),
        X_BS.translation(),
        model.foot_radius,
        kin.leg_joints,
        model.n_joints,
    )
    return est, kin


def replay(
    rec: Recording, config: EstimatorConfig | None = None, keep_inputs: bool = False
) -> dict:
    """The recording through the estimator; returns arrays of estimates, status and timings (and,
    with `keep_inputs`, the `EstimatorInputs` of every tick)."""
    est, kin = make_estimator(config)
    model = kin.model
    terms = DynamicsTerms(kin.plant, model)
    observer = LimbForceObserver(
        {leg: [model.v_start[j] for j in model.leg_joints[leg]] for leg in model.legs},
        OBSERVER_GAIN,
    )
    tau_rows = np.array([model.v_start[j] for j in model.joint_names])
    act = np.array([model.actuator_index[j] for j in model.joint_names])
    q_idx, v_idx = model.joint_q_indices, model.joint_v_indices
    n = rec.t.size
    memory = initial = est.initial_memory(
        rec.true_state[0, : model.nq], rec.true_state[0, model.nq :]
    )
    out_x, out_P, out_status, cost = np.empty((n, model.nq + model.nv)), None, None, np.empty(n)
    forces = np.zeros((n, 4))
    inputs = []
    estimate = est.output(memory)
    for k in range(n):
        p, J, Jw = kin(rec.q_j[k])
        # the caller's momentum observer on the previous estimate's base and this tick's encoders
        qe, ve = estimate.q.copy(), estimate.v.copy()
        qe[q_idx], ve[v_idx] = rec.q_j[k], rec.qd_j[k]
        tm = terms.update(qe, ve)
        tau_u = np.zeros(model.nv)
        tau_u[tau_rows] = rec.tau[k][act]
        observer.update(rec.t[k], tm.M, tm.h, tm.u, tau_u)
        forces[k] = [
            observer.force(leg, tm.J_feet_all[3 * i : 3 * i + 3])[2]
            for i, leg in enumerate(model.legs)
        ]
        u = EstimatorInputs(
            rec.imu[k], rec.q_j[k], rec.qd_j[k], p, J, Jw, rec.schedule[k], forces[k]
        )
        if keep_inputs:
            inputs.append(u)
        start = time.perf_counter()
        memory, estimate = est.step(memory, u)
        cost[k] = time.perf_counter() - start
        out_x[k] = estimate.state
        if out_P is None:
            out_P = np.empty((n, estimate.covariance_diagonal.size))
            out_status = np.empty((n, estimate.status.size))
        out_P[k], out_status[k] = estimate.covariance_diagonal, estimate.status
    return {
        "state": out_x,
        "covariance_diagonal": out_P,
        "status": out_status,
        "cost_s": cost,
        "foot_force_z": forces,
        "memory": memory,
        "inputs": inputs,
        "initial_memory": initial,
    }


def accuracy(rec: Recording, est_state: np.ndarray, settle_s: float = 0.0) -> dict:
    """The issue's figures of the estimate against the true state (from `settle_s` on)."""
    k0 = int(np.searchsorted(rec.t, settle_s))
    return estimator_metrics(rec.true_state[k0:].T, est_state[k0:].T)


def plot(
    rec: Recording, est_state: np.ndarray, path: Path, metrics: dict, what: str | None = None
) -> Path:
    """Estimated against true base velocity (world) and horizontal position, and the height error
    (`rec`: anything with `t` and `true_state`; `what` names the run in the title)."""
    from experiments.common import figure, save

    what = what or f"a recorded {rec.t[-1]:.0f} s trot (open loop)"
    fig, (a, b, c) = figure(
        3,
        f"State estimator on {what}: velocity RMS "
        f"{100 * metrics['estimator_velocity_rms_error_mps']:.1f} cm/s, drift "
        f"{100 * metrics['estimator_drift_per_m']:.2f} % of "
        f"{metrics['estimator_distance_m']:.1f} m",
    )
    X, E = rec.true_state, est_state
    for i, (axis, colour) in enumerate(zip("xyz", ("tab:red", "tab:green", "tab:blue"))):
        a.plot(rec.t, X[:, 28 + i], color=colour, lw=1.0, label=f"$v_{axis}$ true")
        a.plot(rec.t, E[:, 28 + i], color=colour, lw=0.8, ls="--", label=f"$v_{axis}$ estimated")
    for i, (axis, colour) in enumerate(zip("xy", ("tab:red", "tab:green"))):
        b.plot(rec.t, X[:, 4 + i], color=colour, lw=1.0, label=f"{axis} true")
        b.plot(rec.t, E[:, 4 + i], color=colour, lw=0.8, ls="--", label=f"{axis} estimated")
    c.plot(rec.t, 1000 * (E[:, 6] - X[:, 6]), color="tab:blue", lw=1.0)
    a.set_ylabel("base velocity [m/s]", fontsize=9)
    b.set_ylabel("base position [m]", fontsize=9)
    c.set_ylabel("height error [mm]", fontsize=9)
    c.set_xlabel("time [s]", fontsize=9)
    a.legend(fontsize=7, ncol=3, loc="upper right")
    b.legend(fontsize=7, ncol=2, loc="upper left")
    return save(fig, path)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="trot")
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("out/estimator"))
    ap.add_argument(
        "--reuse", action="store_true", help="replay the saved recording instead of recording anew"
    )
    ap.add_argument(
        "--ground-sink-rate",
        type=float,
        default=0.0,
        help="m/s: the estimator's soft-ground model (the sim's SAP contact creeps ~4 mm/s in stance)",
    )
    ap.add_argument("--ground-compliance", type=float, default=0.0, help="m/s per N")
    ap.add_argument("--ground-settling-time", type=float, default=0.0, help="s")
    args = ap.parse_args(argv)
    path = args.out / f"{args.scenario}_recording.npz"
    if args.reuse and path.exists():
        rec = Recording.load(path)
    else:
        start = time.perf_counter()
        rec, _ = record(args.scenario, args.duration, seed=args.seed)
        rec.save(path)
        print(
            f"recorded {rec.t[-1]:.1f} s of {args.scenario} in {time.perf_counter() - start:.0f} s -> {path}"
        )
    res = replay(
        rec,
        EstimatorConfig(
            ground_sink_rate=args.ground_sink_rate,
            ground_compliance=args.ground_compliance,
            ground_settling_time=args.ground_settling_time,
        ),
    )
    metrics = accuracy(rec, res["state"])
    c = res["cost_s"] * 1e6
    metrics.update(
        {
            "estimator_update_median_us": float(np.median(c)),
            "estimator_update_p99_us": float(np.percentile(c, 99)),
        }
    )
    status = res["status"][-1]
    metrics.update(
        {
            "estimator_slips": float(status[STATUS.index("slips")]),
            "estimator_diverged": float(status[STATUS.index("diverged")]),
        }
    )
    metrics["estimator_ground_sink_rate_mps"] = args.ground_sink_rate
    (args.out / f"{args.scenario}_metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    plot(rec, res["state"], args.out / f"{args.scenario}_estimate.png", metrics)
    for k, v in metrics.items():
        print(f"{k:40s} {v:.4g}")
    return metrics


if __name__ == "__main__":
    main()
