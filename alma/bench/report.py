"""`alma bench all`: every benchmark in one run, as JSON and a Markdown table.

The README's performance section is this table (`--readme README.md` rewrites the block
between `<!-- bench:begin -->` and `<!-- bench:end -->`), so every speed figure it shows comes
from one rerunnable command, on the machine it names.
"""

from __future__ import annotations

import datetime
import json
import math
from pathlib import Path

from alma.bench.loop import bench_sim, bench_wbc, machine
from alma.bench.planner import bench_planner
from alma.station.lcm.bench import bench_lcm

BEGIN, END = "<!-- bench:begin -->", "<!-- bench:end -->"
# (the plant alone first: the floor; then the closed loops with their RTF targets of issue 14)
SIM_SCENARIOS = (
    "passive",
    "stand",
    "wbc_stand",
    "gripper_circle",
    "trot",
    "fixed_gripper_trot",
    "door",
    "payload_human",
)


def bench_all(quick: bool = False) -> dict:
    """WBC tick split, planner re-plan vs horizon, sim real-time factor per scenario, and the
    LCM round trip where the LCM backend provides a benchmark. `quick`: small sizes (tests)."""
    results = {"machine": machine(), "date": datetime.date.today().isoformat(), "quick": quick}
    results["wbc"] = bench_wbc(200 if quick else 2000)
    results["planner"] = bench_planner(
        *((5, (1.0,), 0.5, 20) if quick else (200, (0.5, 1.0, 2.0, 4.0), 4.0, 500))
    )
    results["sim"] = {
        name: bench_sim(name, 0.3 if quick else 5.0, 1 if quick else 3)
        for name in (("stand",) if quick else SIM_SCENARIOS)
    }
    results["lcm"] = bench_lcm(quick=quick)
    return results


def _f(x, fmt="{:.1f}") -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else fmt.format(x)


def markdown(r: dict) -> str:
    w = r["wbc"]
    lines = [
        f"Measured by `alma bench all` on {r['machine']}, {r['date']}"
        f"{' (quick sizes)' if r.get('quick') else ''}. Shared 2-core machine: compare ratios "
        "within one run.",
        "",
        "| whole-body controller tick (µs) | median | p99 |",
        "|---|---|---|",
    ]
    for key, label in (
        ("terms", "dynamics terms (M, h, J, J̇u)"),
        ("tasks", "task assembly"),
        ("solve", "hierarchical QP (3 levels)"),
    ):
        lines.append(f"| {label} | {_f(w[key]['median_us'])} | {_f(w[key]['p99_us'])} |")
    if w.get("core"):
        lines.append(
            f"| C++ tick alone | {_f(w['core']['median_us'])} | {_f(w['core']['p99_us'])} |"
        )
    lines.append(
        f"| **tick** (as the LeafSystem calls it) | **{_f(w['tick_median_us'])}** | "
        f"**{_f(w['tick_p99_us'])}** |"
    )
    if w.get("inputs"):
        lines.append(
            f"| reading the inputs (systems upstream evaluated) | "
            f"{_f(w['inputs']['median_us'])} | {_f(w['inputs']['p99_us'])} |"
        )
    lines.append(
        f"| LeafSystem update (inputs + tick + state) | {_f(w['system_update']['median_us'])} | "
        f"{_f(w['system_update']['p99_us'])} |"
    )
    if w.get("isolated"):
        i = w["isolated"]
        lines.append(
            f"| update with fixed inputs − its tick (the adapter's glue) | "
            f"{_f(i['glue_median_us'])} | – |"
        )
    p = r["planner"]
    lines += [
        "",
        "| COM re-plan (ms) | median | p99 |",
        "|---|---|---|",
        f"| one gait cycle, free-height SQP | {_f(p.get('replan_median_ms'), '{:.2f}')} | "
        f"{_f(p.get('replan_p99_ms'), '{:.2f}')} |",
    ]
    lines += [
        "",
        "| simulation (1 ms SAP plant, 400 Hz controller) | real-time factor |",
        "|---|---|",
    ]
    for name, s in r["sim"].items():
        lines.append(f"| {name} | {_f(s['real_time_factor_median'], '{:.2f}')} |")
    lines.append(
        f"| trot with planner + WBC (`alma bench planner`) | {_f(p.get('trot_real_time_factor'), '{:.2f}')} |"
    )
    if "lcm" in r:
        lc = r["lcm"]
        lines += [
            "",
            f"LCM state → command round trip: median {_f(lc.get('round_trip_median_ms'), '{:.2f}')} ms, "
            f"p99 {_f(lc.get('round_trip_p99_ms'), '{:.2f}')} ms.",
        ]
    return "\n".join(lines) + "\n"


def update_readme(path: Path, table: str) -> None:
    text = path.read_text()
    if BEGIN not in text or END not in text:
        raise ValueError(f"{path}: no {BEGIN} … {END} block to replace")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    path.write_text(f"{head}{BEGIN}\n{table}{END}{tail}")


def write(results: dict, json_path: Path | None, md_path: Path | None, readme: Path | None) -> str:
    table = markdown(results)
    if json_path:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(results, indent=1, default=float))
    if md_path:
        md_path.parent.mkdir(parents=True, exist_ok=True)
        md_path.write_text(table)
    if readme:
        update_readme(readme, table)
    return table
