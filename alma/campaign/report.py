"""The campaign report: JSON (every trial), Markdown (summary, worst trials), plots (PNG)."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

from alma.campaign.heatmap import nominal_push_band, plot_heatmaps
from alma.campaign.runner import TrialResult
from alma.campaign.trials import Envelope, Trial

# Safety: none of these inside the nominal envelope (the acceptance asks more: every nominal
# trial succeeds, so a fallback or a scenario's criterion missed fails it too).
SAFETY_REASONS = ("fell", "nan", "torque limits", "joint limits", "speed limits", "error")
# The degradation ladder's rungs (issue 16, item 2), as the run's metrics count them (ticks)
RUNGS = {
    "a: priority 1 relaxed": "priority1_relaxed_ticks",
    "b: arm yields": "arm_yield_ticks",
    "c: solver error held": "solver_hold_ticks",
    "fallback": "fallback_ticks",
}


def summarize(results: list[TrialResult], env: Envelope) -> dict:
    def rate(rs):
        return {
            "trials": len(rs),
            "successes": sum(r.success for r in rs),
            "success_rate": (sum(r.success for r in rs) / len(rs)) if rs else None,
            "falls": sum("fell" in r.reasons for r in rs),
        }

    nominal = [r for r in results if Trial(**r.trial).nominal(env)]
    outside = [r for r in results if not Trial(**r.trial).nominal(env)]
    by_scenario = {}
    for r in results:
        by_scenario.setdefault(r.trial["scenario"], []).append(r)
    reasons: dict[str, int] = {}
    for r in results:
        for why in r.reasons:
            reasons[why] = reasons.get(why, 0) + 1
    return {
        "all": rate(results),
        "nominal": rate(nominal),
        "outside_nominal": rate(outside),
        "by_scenario": {k: rate(v) for k, v in sorted(by_scenario.items())},
        "by_scenario_nominal": {
            k: rate([r for r in v if Trial(**r.trial).nominal(env)])
            for k, v in sorted(by_scenario.items())
        },
        "rungs": {
            label: {
                "ticks": sum(int(r.metrics.get(key, 0) or 0) for r in results),
                "trials": sum(bool(r.metrics.get(key)) for r in results),
            }
            for label, key in RUNGS.items()
        },
        "failure_reasons": dict(sorted(reasons.items(), key=lambda kv: -kv[1])),
        "nominal_failures": [r.trial["index"] for r in nominal if not r.success],
        "nominal_safety_failures": [
            r.trial["index"] for r in nominal if set(r.reasons) & set(SAFETY_REASONS)
        ],
        # ticks over the WBC's joint-speed abort limit that did not last (touchdown spikes, no fall)
        "abort_speed_spikes": sum(
            int(r.metrics.get("abort_speed_spikes", 0) or 0) for r in results
        ),
        "trials_with_speed_spikes": sum(bool(r.metrics.get("abort_speed_spikes")) for r in results),
    }


def _severity(r: TrialResult) -> float:
    m = r.metrics
    return (
        (0 if r.success else 10)
        + float(m.get("max_roll_rad", 0) or 0)
        + float(m.get("max_pitch_rad", 0) or 0)
    )


def write_report(out: Path, results: list[TrialResult], env: Envelope, meta: dict) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    summary = summarize(results, env)
    (out / "campaign.json").write_text(
        json.dumps(
            {
                "meta": meta,
                "summary": summary,
                "trials": [
                    {
                        "trial": r.trial,
                        "success": r.success,
                        "reasons": r.reasons,
                        "metrics": r.metrics,
                        "wall_s": r.wall_s,
                        "error": r.error,
                    }
                    for r in results
                ],
            },
            indent=1,
        )
    )
    plots = _plots(out, results, env)
    heat = plot_heatmaps(out, [r.trial for r in results], [r.success for r in results], env)
    plots += [heat] if heat is not None else []
    worst = sorted(results, key=_severity, reverse=True)[:10]
    seed = meta.get("seed", 0)
    lines = [
        f"# Robustness campaign: {len(results)} trials, seed {seed}",
        "",
        f"Scenarios: {', '.join(meta.get('scenarios', []))}; "
        + (
            f"simulated {meta['duration']} s per trial"
            if meta.get("duration")
            else "each scenario's full duration"
        )
        + f"; {meta.get('backend', 'local')} on {meta.get('machine', '')}.",
        "",
        "| trials | success | rate |",
        "|---|---|---|",
    ]
    for key, label in (
        ("all", "all"),
        ("nominal", "nominal envelope"),
        ("outside_nominal", "outside it"),
    ):
        s = summary[key]
        rate = "–" if s["success_rate"] is None else f"{100 * s['success_rate']:.1f} %"
        lines.append(f"| {label}: {s['trials']} | {s['successes']} | {rate} |")
    unsafe = summary["nominal_safety_failures"]
    failed = summary["nominal_failures"]
    partial = meta.get("planned_trials") and meta["planned_trials"] > len(results)
    lines += [
        "",
        f"Nominal envelope (`{meta.get('envelope', 'Envelope()')}`): μ ≥ "
        f"{env.nominal_friction_min}, payload ≤ {env.nominal_payload_max_kg} kg, push impulse ≤ "
        f"{100 * env.nominal_push_fraction:.0f} % of the measured margin for its direction and "
        f"trot phase, latency ≤ {env.nominal_latency_max_ticks} ticks, mass errors ≤ "
        f"±{100 * env.nominal_mass_error_max:.0f} %, the campaign's sensor noise"
        + (", the state estimator in the loop." if env.nominal_estimator else "."),
        "",
        "Success: no fall, NaN, error, torque-, joint- or speed-limit violation, fallback or "
        "scenario failure.",
        "",
        "**Acceptance** (every nominal trial succeeds): "
        + ("met." if not failed else f"not met, trials {failed}.")
        + (f" Safety failures inside it: trials {unsafe}." if unsafe else ""),
    ]
    if partial:
        lines += [
            "",
            f"**Partial run:** {len(results)} of the {meta['planned_trials']} planned trials.",
        ]
    lines += [
        "",
        "| scenario | trials | success rate | nominal | nominal success | falls outside |",
        "|---|---|---|---|---|---|",
    ]
    for name, s in summary["by_scenario"].items():
        nom = summary["by_scenario_nominal"][name]
        nrate = "–" if nom["success_rate"] is None else f"{100 * nom['success_rate']:.1f} %"
        lines.append(
            f"| {name} | {s['trials']} | {100 * s['success_rate']:.1f} % | {nom['trials']} | "
            f"{nrate} | {s['falls'] - nom['falls']}/{s['trials'] - nom['trials']} |"
        )
    o = summary["outside_nominal"]
    lines += [
        "",
        f"Falls outside the nominal envelope: {o['falls']} of {o['trials']} trials.",
        "",
        "Ladder rungs (ticks, in trials): "
        + ", ".join(f"{k} {v['ticks']} in {v['trials']}" for k, v in summary["rungs"].items())
        + ".",
    ]
    if summary["failure_reasons"]:
        lines += [
            "",
            "Failure reasons: "
            + ", ".join(f"{k} ×{v}" for k, v in summary["failure_reasons"].items()),
        ]
    if summary["abort_speed_spikes"]:
        lines += [
            "",
            f"Joint-speed spikes beyond the WBC's abort limit that did not last its `abort_after_ticks` "
            f"(not acted on): {summary['abort_speed_spikes']} ticks in {summary['trials_with_speed_spikes']} trials.",
        ]
    lines += [
        "",
        "## Worst trials (replay: `alma campaign --seed S --trial I --out DIR`)",
        "",
        "| trial | scenario | ok | μ | payload kg | push N·s @ deg | latency | reasons |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in worst:
        t = r.trial
        lines.append(
            f"| {t['index']} | {t['scenario']} | {'yes' if r.success else 'no'} | {t['friction']:.2f} | "
            f"{t['payload_kg']:.2f} | {t['push_impulse_ns']:.1f} @ {t['push_direction_deg']:.0f} | "
            f"{t['latency_ticks']} | {', '.join(r.reasons) or '–'} |"
        )
    lines += [""] + [f"![{p.stem}]({p.name})" for p in plots]
    (out / "campaign.md").write_text("\n".join(lines) + "\n")
    return summary


def _plots(out: Path, results: list[TrialResult], env: Envelope) -> list[Path]:
    matplotlib.use("Agg")

    if not results:
        return []
    ok = np.array([r.success for r in results])
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    for ax, key, label, bound in (
        (axes[0], "friction", "ground friction μ", env.nominal_friction_min),
        (axes[1], "payload_kg", "unmodelled payload (kg)", env.nominal_payload_max_kg),
        (axes[2], "push_impulse_ns", "push impulse (N·s)", nominal_push_band(env)[0]),
    ):
        x = np.array([r.trial[key] for r in results])
        jitter = np.random.default_rng(0).uniform(-0.15, 0.15, len(x))
        ax.scatter(x[ok], 1 + jitter[ok], s=12, c="tab:green", label="success")
        ax.scatter(x[~ok], jitter[~ok], s=12, c="tab:red", label="failure")
        ax.axvline(bound, color="k", lw=0.8, ls="--")
        ax.set_yticks([0, 1], ["fail", "ok"])
        ax.set_xlabel(label)
    axes[0].legend(loc="center left", fontsize=8)
    fig.tight_layout()
    path = out / "campaign_outcomes.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]
