"""What every experiment script shares: run a scenario with its replay, write metrics.json next
to the paper's numbers, and the figure style."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from alma.run import RunOptions, RunResult, run


def run_scenario(
    scenario, out: Path | None, replay: str | None = "replay.html", duration: float | None = None
) -> RunResult:
    """Simulates `scenario` (its replay written to out/replay when both are given)."""
    record = out / replay if out is not None and replay else None
    return run(scenario, RunOptions(duration=duration, record=record))


def write_metrics(out: Path, metrics: dict, paper: dict) -> Path:
    """metrics.json: the run's metrics and `paper_<key>` for each number the paper reports."""
    out.mkdir(parents=True, exist_ok=True)
    data = dict(metrics)
    data.update({f"paper_{k}": v for k, v in paper.items()})
    path = out / "metrics.json"
    path.write_text(json.dumps(_jsonable(data), indent=2) + "\n")
    return path


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return x


def figure(rows: int, title: str, height: float = 2.2):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(rows, 1, figsize=(7.0, height * rows), sharex=True, squeeze=False)
    fig.suptitle(title, fontsize=10)
    for ax in axes[:, 0]:
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=8)
    return fig, list(axes[:, 0])


def save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def parser(doc: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=doc.splitlines()[0])
    p.add_argument("--out", help="output folder (default: out/<experiment>)")
    p.add_argument(
        "--short", action="store_true", help="the short form the default test suite runs"
    )
    p.add_argument("--scenario", help="a scenario YAML to use instead of the shipped one")
    return p


def report(out: Path, metrics: dict, keys) -> None:
    for k in keys:
        if k in metrics:
            print(
                f"  {k:34s} {metrics[k]}"
                + (f"   (paper: {metrics['paper_' + k]})" if "paper_" + k in metrics else "")
            )
    print(f"wrote {out}/metrics.json, the plot and the replay")


def experiment_main(doc: str, name: str, run_experiment, keys, argv=None) -> int:
    """The command line every experiment script shares: [--out DIR] [--short] [--scenario YAML]."""
    args = parser(doc).parse_args(argv)
    out = Path(args.out or f"out/{name}")
    report(out, run_experiment(out, args.short, args.scenario), keys)
    return 0
