"""The campaign report: JSON (every trial), Markdown (summary, worst trials), plots (PNG)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from alma.campaign.runner import TrialResult
from alma.campaign.trials import Envelope, Trial

# The acceptance: none of these inside the nominal envelope (a fallback tick or a task
# criterion missed is a failure of the trial, not of this check).
SAFETY_REASONS = ("fell", "nan", "torque limits", "joint limits", "error")


def summarize(results: list[TrialResult], env: Envelope) -> dict:
    def rate(rs):
        return {
            "trials": len(rs),
            "successes": sum(r.success for r in rs),
            "success_rate": (sum(r.success for r in rs) / len(rs)) if rs else None,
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
    lines += [
        "",
        f"Nominal envelope: μ ≥ {env.nominal_friction_min}, payload ≤ {env.nominal_payload_max_kg} kg, "
        f"push impulse ≤ {env.nominal_push_impulse_max_ns} N·s.",
        "",
        "**Acceptance** (no fall, NaN, error, torque- or joint-limit violation inside the nominal envelope): "
        + ("met." if not unsafe else f"not met, trials {unsafe}."),
        "",
        "| scenario | trials | success rate |",
        "|---|---|---|",
    ]
    for name, s in summary["by_scenario"].items():
        lines.append(f"| {name} | {s['trials']} | {100 * s['success_rate']:.1f} % |")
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
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not results:
        return []
    ok = np.array([r.success for r in results])
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    for ax, key, label, bound in (
        (axes[0], "friction", "ground friction μ", env.nominal_friction_min),
        (axes[1], "payload_kg", "unmodelled payload (kg)", env.nominal_payload_max_kg),
        (axes[2], "push_impulse_ns", "push impulse (N·s)", env.nominal_push_impulse_max_ns),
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
