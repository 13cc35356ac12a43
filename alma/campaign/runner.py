"""Running trials: one process per trial, on the local cores or on a Ray cluster.

A trial runs in its own worker process (a pool sized to the cores, or a Ray task), builds its
diagram there and returns plain data, so a crash, a NaN or a timeout costs one trial, never the
campaign.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
import traceback
from dataclasses import dataclass, field

from alma.campaign.apply import trial_scenario
from alma.campaign.trials import Trial
from alma.run import RunOptions, run

# Clamping that lasts: a drive saturated for this many consecutive controller ticks (25 ms at
# 400 Hz) has lost the authority the controller counted on. A tick or two (the fallback's PD
# meeting a touchdown impact) is counted in the metrics, not judged.
CLAMP_LASTING_TICKS = 10


@dataclass
class TrialResult:
    trial: dict
    success: bool
    reasons: list[str] = field(default_factory=list)
    metrics: dict = field(default_factory=dict)
    wall_s: float = 0.0
    error: str = ""


def judge(scenario: str, metrics: dict, full_length: bool = True) -> list[str]:
    """Why a run failed (empty: success). Every scenario: no fall, no NaN, no torque-limit
    violation (τ_d clamped for `CLAMP_LASTING_TICKS` ticks in a row, or an applied τ over its
    limit), no joint-limit or joint-speed-limit violation, no solver failure or fallback; plus the scenario's own criterion (the door's opening
    only over the scenario's full duration: a shortened trial cannot open it). The metrics are
    the simulated truth's (`metrics_state`), not the noisy estimate's."""
    reasons = []
    if metrics.get("fell"):
        reasons.append("fell")
    if metrics.get("nan_count", 0):
        reasons.append("nan")
    if metrics.get("clamp_longest_ticks", 0) >= CLAMP_LASTING_TICKS or metrics.get(
        "applied_torque_limit_violations", 0
    ):
        reasons.append("torque limits")
    if metrics.get("joint_limit_violations", 0):
        reasons.append("joint limits")
    if metrics.get("joint_speed_limit_violations", 0):  # |q̇_j| > v_lim,j on the true state
        reasons.append("speed limits")
    if metrics.get("qp_failures", 0):
        reasons.append("qp failures")
    if metrics.get("fallback_ticks", 0):
        reasons.append("fallback")
    if metrics.get("box_dropped"):
        reasons.append("box dropped")
    if full_length and "door_angle_max_deg" in metrics and metrics["door_angle_max_deg"] < 70.0:
        reasons.append("door not opened")
    if "gripper_max_deviation_m" in metrics and metrics["gripper_max_deviation_m"] > 0.05:
        reasons.append("gripper lost its pose")
    return reasons


def run_trial(trial_dict: dict, duration: float | None = None) -> TrialResult:
    """Run one trial (in a worker)."""
    t0 = time.perf_counter()
    try:
        trial = Trial(**trial_dict)
        scenario = trial_scenario(trial)
        full_length = duration is None or duration >= scenario.duration
        if duration is not None:
            scenario.duration = float(duration)
        metrics = run(scenario, RunOptions()).metrics
        reasons = judge(trial.scenario, metrics, full_length)
        return TrialResult(
            trial_dict, not reasons, reasons, _plain(metrics), time.perf_counter() - t0
        )
    except Exception as e:  # a broken trial is a failed trial, reported with its traceback
        return TrialResult(
            trial_dict,
            False,
            ["error"],
            {},
            time.perf_counter() - t0,
            f"{type(e).__name__}: {e}\n{traceback.format_exc(limit=8)}",
        )


def _plain(metrics: dict) -> dict:
    out = {}
    for k, v in metrics.items():
        if isinstance(v, (bool, int, float, str)) or v is None:
            out[k] = v
        elif isinstance(v, (list, tuple)) and all(isinstance(x, (int, float)) for x in v):
            out[k] = [float(x) for x in v]
    return out


def _worker(args):
    trial_dict, duration = args
    return run_trial(trial_dict, duration)


def run_local(trials: list[Trial], duration: float | None, workers: int | None, progress=None):
    """Trials on a process pool of `workers` (default: all cores); results in trial order."""
    workers = workers or os.cpu_count() or 1
    jobs = [(t.to_dict(), duration) for t in trials]
    results = [None] * len(jobs)
    ctx = mp.get_context("spawn")  # a fresh interpreter per worker: no inherited Drake state
    with ctx.Pool(processes=min(workers, max(len(jobs), 1)), maxtasksperchild=8) as pool:
        for i, r in enumerate(pool.imap(_worker, jobs)):
            results[i] = r
            if progress is not None:
                progress(r)
    return results


def run_ray(trials: list[Trial], duration: float | None, address: str, progress=None):
    """Trials as Ray tasks on the cluster at `address` ("local": start a local instance)."""
    import ray  # optional dependency (the `campaign` extra): only a Ray campaign needs it

    started_here = not ray.is_initialized()
    if started_here:
        if address == "local":
            ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
    try:
        remote = ray.remote(num_cpus=1)(run_trial)
        pending = {remote.remote(t.to_dict(), duration): i for i, t in enumerate(trials)}
        results = [None] * len(trials)
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                i = pending.pop(ref)
                results[i] = ray.get(ref)
                if progress is not None:
                    progress(results[i])
        return results
    finally:
        if started_here:
            ray.shutdown()
