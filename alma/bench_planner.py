"""`alma bench planner`: cost of the locomotion planner's optimisations (numbers, no pass/fail).

* **COM planner** (:mod:`alma.planning.com_planner`): wall time of ``ComPlanner.solve`` per
  re-plan (segments and support polygons, structure, SQP, plan) over a receding-horizon sequence
  at 50 Hz, against the horizon length in gait cycles. The inputs are built like the planner's
  in the loop: a :class:`GaitSchedule` of a standard gait, footholds under the hips at
  mid-stance of a COM moving at the commanded velocity (contact points, so the polygons are built
  at every re-plan), and the "measured" state of each re-plan is the previous plan at that time
  plus tracking noise (position 1 mm, velocity 2 cm/s, seeded). The first solve (cold start) is
  reported apart. Modes: ``fixed`` height (one exact QP; what `trot` runs in the loop) and
  ``free`` height (the SQP, nonlinear ZMP constraint; what gaits with flight phases run), also on
  ``running_trot`` (flight phases). "in QP" is the part of a re-plan spent in the QP solver;
  "feas" the fraction of feasible plans (half a running-trot cycle is too short a horizon: the
  synthetic state, fed back from the plan, drifts off the fixed footholds).
* **Foothold QP** (:func:`alma.planning.footholds.plan_footholds`): per call, for one leg (as the
  loop calls it) and for the two legs of a trot pair.
* **trot in the loop**: real-time factor of the `trot` scenario (sim station + planner + WBC)
  for a short run, and the COM re-plan times recorded by the planner inside it.

The headline keys ``replan_median_ms`` / ``replan_p99_ms`` are the free-height SQP on trot with
a one-gait-cycle horizon (the more expensive of the two modes); ``trot_real_time_factor`` is the
closed-loop run.
"""

from __future__ import annotations

import math
import time

import numpy as np

from alma.planning.com_planner import ComPlanner, ComPlannerParams
from alma.planning.gait import standard_gaits
from alma.planning.gait_schedule import GaitSchedule
from alma.planning.support_polygon import centroid, support_polygon

HIPS = {"LF": (0.35, 0.2), "RF": (0.35, -0.2), "LH": (-0.35, 0.2), "RH": (-0.35, -0.2)}
H_NOM = 0.5  # [m] COM height above the ground
# schedule origin shift so that t = 0 lies inside a support phase (not at an event)
_OFFSET = {"trot": 0.36, "running_trot": 0.09, "pace": 0.36, "static_walk": 0.9, "pronk": 0.27}


def gait_phases(gait, schedule: GaitSchedule, offset: float, horizon: float, v) -> list:
    """(t_start, t_end, contact points (N, 3) | None) over the horizon: every stance foot under
    its hip at the mid-stance time of a COM moving at ``v`` from the origin at t = 0."""
    out = []
    for ph in schedule.support_phases(horizon):
        tm, pts = 0.5 * (ph.t_start + ph.t_end), []
        for leg in ph.stance_legs:
            d, T = gait.duty(leg), gait.cycle_time
            phi = ((tm + offset) / T - gait.touchdown(leg)) % 1.0
            t_mid = tm - phi * T + 0.5 * d * T if d < 1.0 else tm
            pts.append((HIPS[leg][0] + v[0] * t_mid, HIPS[leg][1] + v[1] * t_mid, 0.0))
        out.append((ph.t_start, ph.t_end, np.array(pts) if pts else None))
    return out


def _stats_ms(seconds) -> dict:
    ms = np.asarray(seconds, dtype=float) * 1e3
    if ms.size == 0:
        return {"median_ms": math.nan, "p99_ms": math.nan, "max_ms": math.nan}
    return {
        "median_ms": float(np.median(ms)),
        "p99_ms": float(np.percentile(ms, 99)),
        "max_ms": float(ms.max()),
    }


def bench_com(
    gait_name: str = "trot",
    cycles: float = 1.0,
    height_mode: str = "fixed",
    replans: int = 200,
    rate_hz: float = 50.0,
    v=(0.5, 0.0),
    solver: str | None = None,
    seed: int = 0,
    structure_cache: int | None = None,
) -> dict:
    """Per-re-plan cost of the COM planner over a receding-horizon sequence (module doc).
    ``structure_cache=0`` rebuilds the duration-dependent structure at every re-plan."""
    gait = standard_gaits()[gait_name]
    horizon = cycles * gait.cycle_time
    kw = {"solver": solver} if solver else {}
    if structure_cache is not None:
        kw["structure_cache"] = structure_cache
    planner = ComPlanner(
        ComPlannerParams(horizon=horizon, height_mode=height_mode, w_centroid=0.0, **kw)
    )
    off, rng = _OFFSET[gait_name], np.random.default_rng(seed)
    sch = GaitSchedule(gait, t_start=-off)
    sch.advance_to(0.0)
    ph = gait_phases(gait, sch, off, horizon, v)
    first = ph[0][2]  # start above the centroid of the first support (none: the origin)
    c = centroid(support_polygon(first).vertices) if first is not None else np.zeros(2)
    p = np.array([c[0], c[1], H_NOM])
    state = (p, np.array([v[0], v[1], 0.0]), np.zeros(3))
    plan = planner.solve(0.0, *state, ph, v, H_NOM)
    cold = plan.solve_time
    times, qp, iters, feasible, segs, nvar, rows = [], [], [], 0, [], [], []
    for i in range(1, replans + 1):
        t = i / rate_hz
        sch.advance_to(t)
        ph = gait_phases(gait, sch, off, horizon, v)
        pm, vm, am = plan.evaluate(t)
        pm = pm + rng.normal(0.0, 1e-3, 3)
        vm = vm + rng.normal(0.0, [0.02, 0.02, 0.005])
        plan = planner.solve(t, pm, vm, am, ph, v, H_NOM)
        times.append(plan.solve_time)
        qp.append(plan.qp_time)
        iters.append(plan.iterations)
        feasible += plan.feasible
        segs.append(len(plan.segments))
        nvar.append(planner.last_problem_size[0])
        rows.append(planner.last_problem_size[1])
    hits, misses = planner.structure_hits, planner.structure_misses
    return {
        "gait": gait_name,
        "height_mode": height_mode,
        "cycles": cycles,
        "horizon_s": horizon,
        "replans": len(times),
        "rate_hz": rate_hz,
        "solver": planner.params.solver,
        **_stats_ms(times),
        "cold_start_ms": 1e3 * cold,
        "qp_solver_median_ms": _stats_ms(qp)["median_ms"],
        "qp_per_replan": float(np.mean(iters)) if iters else 0.0,
        "feasible_fraction": feasible / max(len(times), 1),
        "segments": float(np.mean(segs)) if segs else 0.0,
        "variables": float(np.mean(nvar)) if nvar else 0.0,
        "constraint_rows": float(np.mean(rows)) if rows else 0.0,
        "structure_cache_hit_rate": hits / max(hits + misses, 1),
    }


def bench_footholds(calls: int = 500, seed: int = 0) -> dict:
    """Foothold QP per call: one leg (as the loop calls it) and a trot pair (LF + RH)."""
    from alma.planning.footholds import plan_footholds

    rng = np.random.default_rng(seed)
    out = {}
    for name, legs in (("one_leg", ("LF",)), ("two_legs", ("LF", "RH"))):
        ts = []
        for _ in range(calls):
            com = rng.normal(0.0, 0.05, 2)
            v_meas = np.array([0.5, 0.0]) + rng.normal(0.0, 0.05, 2)
            prev = {leg: np.array(HIPS[leg]) + com + rng.normal(0.0, 0.02, 2) for leg in legs}
            t0 = time.perf_counter()
            plan_footholds(
                legs,
                HIPS,
                com,
                v_meas,
                H_NOM,
                0.1,
                (0.5, 0.0),
                0.2,
                {leg: 0.2 for leg in legs},
                {leg: 0.48 for leg in legs},
                prev,
            )
            ts.append(time.perf_counter() - t0)
        out[name] = _stats_ms(ts)
    return out


def bench_trot_loop(duration: float = 4.0) -> dict:
    """Real-time factor of the `trot` scenario (planner + WBC on the sim station)."""
    from alma.run import RunOptions, run
    from alma.scenario import load_scenario

    result = run(load_scenario("trot"), RunOptions(duration=duration))
    m = result.metrics
    core = result.built.references.core
    solves = list(core.diag.com_solve_times)
    wall = float(m["wall_time_s"])
    hits, misses = core.com.structure_hits, core.com.structure_misses
    return {
        "sim_seconds": duration,
        "wall_time_s": wall,
        "real_time_factor": float(m["real_time_factor"]),
        "fell": bool(m["fell"]),
        "com_replans": len(solves),
        **{f"com_replan_{k}": v for k, v in _stats_ms(solves).items()},
        "com_planner_wall_fraction": float(sum(solves)) / wall if wall > 0 else math.nan,
        "com_horizon_s": core.com.params.horizon,
        "com_height_mode": core.com.params.height_mode,
        "com_structure_cache_hit_rate": hits / max(hits + misses, 1),
    }


def _growth_exponents(rows: list[dict]) -> list[float]:
    """Local exponents k of median cost ~ horizon^k between consecutive horizons."""
    out = []
    for a, b in zip(rows, rows[1:]):
        ok = a["median_ms"] > 0 and b["median_ms"] > 0 and b["horizon_s"] != a["horizon_s"]
        out.append(
            math.log(b["median_ms"] / a["median_ms"]) / math.log(b["horizon_s"] / a["horizon_s"])
            if ok
            else math.nan
        )
    return out


def bench_planner(
    replans: int = 200,
    cycles=(0.5, 1.0, 2.0, 4.0),
    trot_duration: float = 4.0,
    foothold_calls: int = 500,
    solver: str | None = None,
) -> dict:
    """All of the module docstring; prints a table and returns the JSON-able results."""
    from alma.bench import machine

    cases = [("trot", "fixed"), ("trot", "free"), ("running_trot", "free")]
    sweep = {
        f"{g}_{m}": [bench_com(g, c, m, replans, solver=solver) for c in cycles] for g, m in cases
    }
    one = {
        key: next((r for r in rows if r["cycles"] == 1.0), rows[0]) for key, rows in sweep.items()
    }
    result = {
        "benchmark": "planner",
        "machine": machine(),
        "replan_median_ms": one["trot_free"]["median_ms"],
        "replan_p99_ms": one["trot_free"]["p99_ms"],
        "replan_horizon_cycles": one["trot_free"]["cycles"],
        "replan_fixed_height_median_ms": one["trot_fixed"]["median_ms"],
        "replan_fixed_height_p99_ms": one["trot_fixed"]["p99_ms"],
        "horizon_sweep": sweep,
        "growth_exponents": {key: _growth_exponents(rows) for key, rows in sweep.items()},
        "uncached_one_cycle": {
            f"trot_{m}": bench_com("trot", 1.0, m, replans, solver=solver, structure_cache=0)
            for m in ("fixed", "free")
        },
        "foothold_qp": bench_footholds(foothold_calls),
    }
    if trot_duration > 0.0:
        loop = bench_trot_loop(trot_duration)
        result["trot_loop"] = loop
        result["trot_real_time_factor"] = loop["real_time_factor"]
    else:
        result["trot_real_time_factor"] = math.nan
    _print(result)
    return _json_safe(result)


def _json_safe(x):
    """NaN / inf -> None (strict JSON), recursively."""
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _print(r: dict) -> None:
    print(f"alma bench planner — on {r['machine']}")
    print("  COM planner per re-plan (50 Hz receding horizon, warm-started; ms)")
    print(
        f"  {'case':20s} {'cycles':>6s} {'horizon':>8s} {'median':>7s} {'p99':>7s} {'cold':>7s} "
        f"{'in QP':>6s} {'QPs':>5s} {'segs':>5s} {'vars':>5s} {'rows':>5s} {'feas':>5s} "
        f"{'cache':>5s}"
    )
    for key, rows in r["horizon_sweep"].items():
        for x in rows:
            print(
                f"  {key:20s} {x['cycles']:6.2f} {x['horizon_s']:7.2f}s {x['median_ms']:7.2f} "
                f"{x['p99_ms']:7.2f} {x['cold_start_ms']:7.2f} {x['qp_solver_median_ms']:6.2f} "
                f"{x['qp_per_replan']:5.2f} "
                f"{x['segments']:5.1f} {x['variables']:5.0f} {x['constraint_rows']:5.0f} "
                f"{x['feasible_fraction']:5.2f} {x['structure_cache_hit_rate']:5.2f}"
            )
        ks = [f"{k:.2f}" for k in r["growth_exponents"][key] if math.isfinite(k)]
        if ks:
            print(f"  {'':20s} median ~ horizon^k between successive horizons: k = {', '.join(ks)}")
    for key, x in r["uncached_one_cycle"].items():
        print(
            f"  {key + ', no cache':20s} {x['cycles']:6.2f} {x['horizon_s']:7.2f}s "
            f"{x['median_ms']:7.2f} {x['p99_ms']:7.2f}"
        )
    for name, s in r["foothold_qp"].items():
        print(
            f"  foothold QP, {name:9s}: median {1e3 * s['median_ms']:.0f} µs, "
            f"p99 {1e3 * s['p99_ms']:.0f} µs"
        )
    if "trot_loop" in r:
        lp = r["trot_loop"]
        print(
            f"  trot loop: {lp['sim_seconds']:.1f} s simulated in {lp['wall_time_s']:.2f} s, "
            f"real-time factor {lp['real_time_factor']:.2f}; {lp['com_replans']} COM re-plans, "
            f"median {lp['com_replan_median_ms']:.2f} ms, p99 {lp['com_replan_p99_ms']:.2f} ms "
            f"({100 * lp['com_planner_wall_fraction']:.1f} % of the wall time; horizon "
            f"{lp['com_horizon_s']:.2f} s, {lp['com_height_mode']} height, structure cache hits "
            f"{100 * lp['com_structure_cache_hit_rate']:.0f} %)"
        )
    print(
        f"  headline (trot, free-height SQP, {r['replan_horizon_cycles']:g} cycle): median "
        f"{r['replan_median_ms']:.2f} ms, p99 {r['replan_p99_ms']:.2f} ms"
    )
