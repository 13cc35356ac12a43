"""`make check-readme`: every measured figure in the README, measured again by its command.

Each figure carries an annotation right after it (an HTML comment: invisible when rendered)::

    **0.61 m**<!-- check exp:fixed_gripper_trot: torso_travel_m = 0.61 m ± 0.005 -->

    <!-- check SOURCE: EXPR = VALUE [UNIT] ± TOL [slow] -->

* SOURCE, where the number comes from (`COMMANDS`): `run:NAME` is `alma run NAME --metrics ...`
  (a shipped scenario, full length), `exp:NAME` / `exp-short:NAME` `python -m experiments.NAME
  --out ...` (without / with `--short`), `push:DIRECTION:PHASE` one cell of the push-margin grid
  (`experiments.push_margins`), `file:PATH` a committed metrics file (the campaign's report: its
  command takes hours, its report is the record).
* EXPR, a Python expression over the metrics file's top-level keys (`torso_travel_m`,
  `summary["nominal"]["trials"]`) and the helpers of `helpers()` (`seg(3.0)[0]`: the achieved vx
  of the velocity segment measured from t0 = 3 s; `margin()`: a push-margin bracket).
* VALUE, the figure as the README prints it (a number or a list of numbers), in UNIT (`UNITS`:
  mm, cm, %, ...; the metric itself is in SI), TOL the tolerance in that unit. The figure must
  stand in the text just before the annotation.
* `slow`: checked only with `--slow` (the full push-margin grid, ~25 min on the project machine).

    python scripts/check_readme.py [--slow] [--only SOURCE ...] [--reuse] [--print | --update]

runs each command once (its metrics go to `out/readme/`), prints a table and exits 1 when a
figure is not reproduced within its tolerance. `--print` prints the measured values in the
README's units and decimals; `--update` writes them into the README (figure and annotation) to
refresh it after a change that moves the numbers (a sign that flips needs a hand edit).
`--reuse` takes metrics files already in
`out/readme/`. `--list` prints the annotations and their commands, running nothing.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = Path("out/readme")
ANNOTATION = re.compile(
    r"<!-- check (?P<source>[\w:./-]+): (?P<expr>.+?) = (?P<value>\[[^\]]*\]|-?[\d.]+)"
    r" ?(?P<unit>[^\s±]*) ± (?P<tol>[\d.]+)(?P<slow> slow)? -->"
)
UNITS = {
    "": 1.0,
    "m": 1.0,
    "mm": 1e-3,
    "cm": 1e-2,
    "%": 1e-2,
    "kg": 1.0,
    "rad": 1.0,
    "°": 1.0,
    "m/s": 1.0,
    "rad/s": 1.0,
    "N": 1.0,
    "N·s": 1.0,
    "ms": 1e-3,
    "s": 1.0,
    "min": 60.0,
}
PYTHON = sys.executable


@dataclass
class Check:
    line: int  # 1-based
    source: str
    expr: str
    value: str  # as printed
    unit: str
    tol: float
    tol_text: str
    slow: bool
    span: tuple  # the annotation's (start, end) in the README text

    @property
    def numbers(self) -> list[float]:
        return [float(x) for x in re.findall(r"-?[\d.]+", self.value)]

    @property
    def decimals(self) -> list[int]:
        return [
            len(x.split(".")[1]) if "." in x else 0 for x in re.findall(r"-?[\d.]+", self.value)
        ]


def parse(text: str) -> list[Check]:
    """Every annotation of the README text; raises ValueError on one that does not parse, names
    an unknown unit or does not follow its figure."""
    out = []
    for m in re.finditer(r"(?<!`)<!-- check .*?-->", text):  # (in backticks: the syntax, quoted)
        line = text.count("\n", 0, m.start()) + 1
        a = ANNOTATION.fullmatch(m.group(0))
        if a is None:
            raise ValueError(f"README line {line}: cannot parse {m.group(0)!r}")
        if a["unit"] not in UNITS:
            raise ValueError(
                f"README line {line}: unknown unit {a['unit']!r} (known: {', '.join(UNITS)})"
            )
        c = Check(
            line,
            a["source"],
            a["expr"],
            a["value"],
            a["unit"],
            float(a["tol"]),
            a["tol"],
            bool(a["slow"]),
            (m.start(), m.end()),
        )
        before = text[text.rfind("\n", 0, m.start()) + 1 : m.start()]
        if not all(_shown(x, before) for x in re.findall(r"-?[\d.]+", c.value)):
            raise ValueError(
                f"README line {line}: the figure {c.value} does not stand before its annotation"
            )
        out.append(c)
    return out


def _shown(number: str, before: str) -> bool:
    """`number` among the last figures printed before an annotation (a minus may be a − sign)."""
    tail = before[-120:].replace("−", "-")
    return re.search(r"(?<![\d.])" + re.escape(number) + r"(?![\d])", tail) is not None or (
        number.startswith("-")
        and re.search(r"(?<![\d.])" + re.escape(number[1:]) + r"(?![\d])", tail) is not None
    )


def command(source: str) -> tuple[list[str] | None, Path]:
    """(argv, metrics file) of a source (argv None: the file is the record)."""
    kind, _, rest = source.partition(":")
    if kind == "run":
        path = OUT / "run" / f"{rest}.json"
        return [str(Path(PYTHON).parent / "alma"), "run", rest, "--metrics", str(path)], path
    if kind in ("exp", "exp-short"):
        short = kind == "exp-short"
        out = OUT / kind / rest
        return [PYTHON, "-m", f"experiments.{rest}", "--out", str(out)] + (
            ["--short"] if short else []
        ), out / "metrics.json"
    if kind == "push":
        direction, phase = rest.split(":")
        path = OUT / "push" / f"{direction}-{phase}.json"
        return [
            PYTHON,
            "-m",
            "experiments.push_margins",
            "--directions",
            direction,
            "--phases",
            phase,
            "--json",
            str(path),
        ], path
    if kind == "file":
        return None, ROOT / rest
    raise ValueError(
        f"unknown source kind {kind!r} in {source!r} (run, exp, exp-short, push, file)"
    )


def helpers(metrics: dict) -> dict:
    """Names an EXPR may use beside the metrics' own keys."""

    def seg(t0: float) -> list:
        """The achieved (vx, vy, yaw rate) of the velocity segment measured from t0."""
        return next(s for s in metrics["velocity_segments"] if abs(s["t0"] - t0) < 1e-6)["achieved"]

    def margin(direction: str, phase: float) -> list:
        """[largest survived, smallest fallen] impulse of a push-margin cell."""
        r = next(
            r
            for r in metrics["margins"]
            if r["direction"] == direction and abs(r["phase"] - phase) < 1e-9
        )
        return [r["survived_Ns"], r["fell_Ns"]]

    def events(key: str) -> list:
        return [e[key] for e in metrics["early_touchdown_events"]]

    def trial(index: int) -> dict:
        """A campaign report's trial."""
        return next(t for t in metrics["trials"] if t["trial"]["index"] == index)

    def outside() -> list:
        """A campaign report's trials outside the nominal envelope (the default `Envelope`)."""
        from alma.campaign.trials import Envelope, Trial

        return [t for t in metrics["trials"] if not Trial(**t["trial"]).nominal(Envelope())]

    return {
        "seg": seg,
        "margin": margin,
        "events": events,
        "trial": trial,
        "outside": outside,
        "math": math,
    }


def evaluate(check: Check, metrics: dict) -> list[float]:
    """The measured value(s) of a check, in the README's unit."""
    names = {
        **metrics,
        **helpers(metrics),
        "__builtins__": {
            "max": max,
            "min": min,
            "abs": abs,
            "len": len,
            "sum": sum,
            "round": round,
        },
    }
    v = eval(
        check.expr, names
    )  # (the README is the repository's own text; globals: comprehensions see them)
    values = v if isinstance(v, (list, tuple)) else [v]
    return [float(x) / UNITS[check.unit] for x in values]


def matches(check: Check, measured: list[float]) -> bool:
    return len(measured) == len(check.numbers) and all(
        math.isfinite(m) and abs(m - v) <= check.tol + 1e-12
        for m, v in zip(measured, check.numbers)
    )


def formatted(check: Check, measured: list[float]) -> str:
    parts = [f"{m:.{d}f}" for m, d in zip(measured, check.decimals)]
    return f"[{', '.join(parts)}]" if check.value.startswith("[") else parts[0]


def run_sources(checks: list[Check], reuse: bool) -> dict[str, dict | str]:
    """source -> its metrics (or the error that kept it from them), each command run once."""
    results: dict[str, dict | str] = {}
    for source in dict.fromkeys(c.source for c in checks):
        argv, path = command(source)
        if argv is not None and not (reuse and path.is_file()):
            print(f"$ {shlex.join(argv)}", flush=True)
            done = subprocess.run(
                argv, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
            )
            if done.returncode:
                results[source] = f"exit {done.returncode}: {done.stderr.strip().splitlines()[-1:]}"
                continue
        full = path if path.is_absolute() else ROOT / path
        results[source] = (
            json.loads(full.read_text()) if full.is_file() else f"no metrics file {path}"
        )
    return results


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--readme", default=str(ROOT / "README.md"))
    p.add_argument(
        "--slow", action="store_true", help="also the slow figures (the full push-margin grid)"
    )
    p.add_argument(
        "--only", nargs="+", metavar="SOURCE", help="only these sources (e.g. run:trot exp:door)"
    )
    p.add_argument("--reuse", action="store_true", help="take metrics files already in out/readme/")
    p.add_argument(
        "--list", action="store_true", help="list the annotations and their commands; run nothing"
    )
    group = p.add_mutually_exclusive_group()
    group.add_argument(
        "--print", action="store_true", help="print the measured values in the README's units"
    )
    group.add_argument(
        "--update", action="store_true", help="write the measured values into the README"
    )
    args = p.parse_args(argv)
    readme = Path(args.readme)
    text = readme.read_text()
    checks = [
        c
        for c in parse(text)
        if (args.slow or not c.slow) and (not args.only or c.source in args.only)
    ]
    if args.list:
        for c in checks:
            argv_, path = command(c.source)
            print(
                f"line {c.line:4d}  {c.expr} = {c.value} {c.unit}  <- {shlex.join(argv_) if argv_ else path}"
            )
        return 0
    results = run_sources(checks, args.reuse)
    rows, bad, updates = [], 0, []
    for c in checks:
        r = results[c.source]
        try:
            measured = evaluate(c, r) if isinstance(r, dict) else None
        except Exception as e:  # a key the metrics do not have: a mismatch, shown
            measured, r = None, f"{type(e).__name__}: {e}"
        ok = measured is not None and matches(c, measured)
        bad += not ok
        shown = formatted(c, measured) if measured is not None else str(r)
        rows.append(
            (
                c.line,
                c.source,
                c.expr,
                f"{c.value} {c.unit}".strip(),
                f"{shown} {c.unit}".strip(),
                f"± {c.tol_text}",
                "ok" if ok else "MISMATCH",
            )
        )
        if measured is not None and shown != c.value:
            updates.append((c, shown))
    widths = [
        max(
            len(str(row[i]))
            for row in rows + [("line", "source", "figure", "README", "measured", "tol", "")]
        )
        for i in range(7)
    ]
    for row in [("line", "source", "figure", "README", "measured", "tol", "")] + rows:
        print("  ".join(str(x).ljust(w) for x, w in zip(row, widths)))
    skipped = len(parse(text)) - len(checks)
    print(
        f"{len(checks) - bad} of {len(checks)} figures reproduced"
        + (f" ({skipped} not checked: slow or --only)" if skipped else "")
    )
    if args.print:
        for c, shown in updates:
            print(f"line {c.line}: {c.expr}: {c.value} -> {shown} {c.unit}")
    if args.update and updates:
        readme.write_text(update(text, updates))
        print(f"updated {len(updates)} figures in {readme}")
    return 1 if bad and not args.update else 0


def update(text: str, updates: list) -> str:
    """The README with each check's figure (the last ones before its annotation, and the
    annotation's own VALUE) replaced by the measured one. (A sign that flips needs a hand edit
    of the text: the figure's digits are replaced, a − sign is left as it is.)"""
    for c, new in sorted(updates, key=lambda u: -u[0].span[0]):
        start, end = c.span
        note = text[start:end].replace(f"= {c.value}", f"= {new}", 1)
        line_start = text.rfind("\n", 0, start) + 1
        before = text[line_start:start]
        limit = len(before)
        for old, fresh in reversed(
            list(zip(re.findall(r"-?[\d.]+", c.value), re.findall(r"-?[\d.]+", new)))
        ):
            old, fresh = old.lstrip("-"), fresh.lstrip("-")
            k = before.rfind(old, 0, limit)
            if k >= 0:
                before, limit = before[:k] + fresh + before[k + len(old) :], k
        text = text[:line_start] + before + note + text[end:]
    return text


if __name__ == "__main__":
    raise SystemExit(main())
