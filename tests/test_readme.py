"""The README's measured figures are annotated with their commands (`scripts/check_readme.py`;
`make check-readme` reruns them all, too long for this suite): every annotation parses, stands
right after its figure and names a real command and real metric keys; the figures read from
committed files (the campaign's report) are checked here in full."""

from __future__ import annotations

import ast
import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("check_readme", ROOT / "scripts" / "check_readme.py")
check_readme = sys.modules["check_readme"] = importlib.util.module_from_spec(spec)
spec.loader.exec_module(check_readme)


@pytest.fixture(scope="module")
def checks():
    return check_readme.parse((ROOT / "README.md").read_text())


def _code_words() -> set[str]:
    words = set()
    for path in list((ROOT / "alma").rglob("*.py")) + list((ROOT / "experiments").glob("*.py")):
        words |= set(re.findall(r"\w+", path.read_text()))
    return words


def test_every_annotation_names_a_real_command_and_real_metric_keys(checks):
    from alma.scenario import shipped_scenarios
    from experiments.push_margins import DIRECTIONS

    assert len(checks) > 100
    shipped, words = set(shipped_scenarios()), _code_words()
    helpers = set(check_readme.helpers({})) | {"max", "min", "abs", "len", "sum", "round", "t"}
    for c in checks:
        kind, _, rest = c.source.partition(":")
        if kind == "run":
            assert rest in shipped, c
        elif kind in ("exp", "exp-short"):
            assert (ROOT / "experiments" / f"{rest}.py").is_file(), c
        elif kind == "push":
            direction, phase = rest.split(":")
            assert direction in DIRECTIONS and 0.0 <= float(phase) < 1.0, c
        else:
            assert kind == "file" and (ROOT / rest).is_file(), c
        argv, _ = check_readme.command(c.source)
        assert (argv is None) == (kind == "file"), c
        names = {
            re.sub(r"_[\d.]+kg$", "", n.id)  # (payload_human's 5 kg run: KEY_5kg)
            for n in ast.walk(ast.parse(c.expr, mode="eval"))
            if isinstance(n, ast.Name)
        }
        if kind != "file":  # a metric key the code writes (the file sources are evaluated below)
            assert names - helpers <= words, (c, names - helpers - words)
        assert c.tol >= 0 and c.numbers, c


def test_the_figures_from_committed_reports_are_reproduced(checks):
    files = [c for c in checks if c.source.startswith("file:")]
    assert files
    results = check_readme.run_sources(files, reuse=True)
    for c in files:
        assert check_readme.matches(c, check_readme.evaluate(c, results[c.source])), c


def test_a_figure_that_does_not_stand_before_its_annotation_is_refused():
    ok = "torso 0.61 m<!-- check run:trot: torso_travel_m = 0.61 m ± 0.005 -->"
    assert check_readme.parse(ok)[0].numbers == [0.61]
    with pytest.raises(ValueError, match="does not stand"):
        check_readme.parse("torso 0.62 m<!-- check run:trot: torso_travel_m = 0.61 m ± 0.005 -->")
    with pytest.raises(ValueError, match="unknown unit"):
        check_readme.parse("0.61 ft<!-- check run:trot: torso_travel_m = 0.61 ft ± 0.005 -->")
    with pytest.raises(ValueError, match="cannot parse"):
        check_readme.parse("0.61 m<!-- check run:trot torso_travel_m 0.61 -->")


def test_update_rewrites_the_figure_and_its_annotation():
    text = (
        "walks 1.82 m<!-- check run:x: d = 1.82 m ± 0.005 --> and 42.5–43.8<!-- check push:front:0.0: "
        'margin("front", 0.0) = [42.5, 43.8] N·s ± 0.05 -->'
    )
    a, b = check_readme.parse(text)
    new = check_readme.update(text, [(a, "2.34"), (b, "[42.5, 44.0]")])
    assert new == text.replace("1.82", "2.34").replace("43.8", "44.0")
    assert [c.numbers for c in check_readme.parse(new)] == [[2.34], [42.5, 44.0]]
