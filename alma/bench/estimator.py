"""`alma bench estimator`: the state estimator's cost per 400 Hz tick (prints numbers only).

A closed-loop trot is recorded (the sim station's IMU and encoders, `experiments.estimator_replay`),
replayed once through the reference to get every tick's inputs, then each variant steps through
the same ticks, timed per tick in the same run:

- `python`: the numpy reference `StateEstimator.step` (leg kinematics given);
- `native`: the compiled core `NativeStateEstimator.step` (the same inputs);
- `native_encoders`: the compiled tick from the raw sensors (its own Pinocchio leg kinematics);
- `pipeline_python`, `pipeline_native`: the whole tick of the `StateEstimator` system
  (`EstimatorPipeline.step`: momentum observer, dynamics terms, kinematics, filter).
"""

from __future__ import annotations

import time

import numpy as np

from alma.estimation.estimator_pipeline import EstimatorPipeline
from alma.estimation.native_estimator import NativeStateEstimator
from experiments.estimator_replay import make_estimator, record, replay


def _timed(fn, items) -> np.ndarray:
    out = np.empty(len(items))
    for k, item in enumerate(items):
        start = time.perf_counter()
        fn(item)
        out[k] = time.perf_counter() - start
    return out


def bench_estimator(ticks: int = 2000, scenario: str = "trot", seed: int = 0) -> dict:

    rec, _ = record(scenario, duration=ticks / 400.0 + 0.01, seed=seed)
    res = replay(rec, keep_inputs=True)
    inputs = res["inputs"][:ticks]
    est, kin = make_estimator()
    native = NativeStateEstimator(est, kin.model)
    results = {}

    def run(name, step, memory):
        state = {"m": memory}

        def one(u):
            state["m"] = step(state["m"], u)

        c = _timed(one, inputs) * 1e6
        results[name] = {
            "median_us": float(np.median(c)),
            "p99_us": float(np.percentile(c, 99)),
            "mean_us": float(np.mean(c)),
        }

    m0 = res["initial_memory"]
    run("python", lambda m, u: est.step(m, u)[0], m0)
    run("native", lambda m, u: native.step(m, u)[0], m0)
    run(
        "native_encoders",
        lambda m, u: native.step_encoders(
            m, u.imu, u.joint_positions, u.joint_velocities, u.contact_schedule, u.foot_force_z
        )[0],
        m0,
    )
    for backend in ("python", "native"):
        pipe = EstimatorPipeline(kin.model, backend=backend)
        tick = {"k": 0}

        def step(m, u, pipe=pipe, tick=tick):
            k = tick["k"]
            tick["k"] += 1
            return pipe.step(
                m,
                rec.t[k],
                u.imu,
                u.joint_positions,
                u.joint_velocities,
                rec.tau[k],
                u.contact_schedule,
            )[0]

        run(
            f"pipeline_{backend}",
            step,
            pipe.initial_memory(rec.true_state[0, :25], rec.true_state[0, 25:]),
        )
    print(f"state estimator, {len(inputs)} ticks of a recorded {scenario} (µs per tick, one run):")
    for name, r in results.items():
        print(
            f"  {name:18s} median {r['median_us']:8.1f}   p99 {r['p99_us']:8.1f}"
            f"   mean {r['mean_us']:8.1f}"
        )
    ratio = results["python"]["median_us"] / results["native"]["median_us"]
    pipeline = results["pipeline_python"]["median_us"] / results["pipeline_native"]["median_us"]
    print(
        f"  python / native filter tick (median): {ratio:.1f}x; "
        f"pipeline python / native: {pipeline:.1f}x"
    )
    results["python_over_native"] = ratio
    return results
