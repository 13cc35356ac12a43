"""Every scenario mistake is one line naming the file and the field (exit 2), never a traceback.

Hypothesis mutates the shipped scenarios field by field, as a new user's typos would: wrong types,
unknown names and fields, wrong vector lengths, flipped signs, zeros, huge and non-finite values,
reversed and truncated lists, renamed keys and tags. Every mutant either loads and runs (a short
`alma run`), or `alma run` exits 2 with one line that starts with the file and names the mutated
field (or the block that holds it). A traceback, another exit code or a message without the field
fails the test.
"""

from __future__ import annotations

import contextlib
import io
import math
import re

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydrake.common.yaml import yaml_dump, yaml_load

from alma.cli import main
from alma.scenario import ScenarioError, load_scenario, shipped_scenarios

SHIPPED = shipped_scenarios()
RUN_S = "0.01"  # simulated seconds a mutant that loads is run for


def leaves(node, path=()):
    """(path, value) of every field, list item and mapping in a raw YAML tree."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield path + (k,), v
            if k != "_tag":
                yield from leaves(v, path + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield path + (i,), v
            yield from leaves(v, path + (i,))


def field_name(path) -> str:
    """('locomotion', 'commands', 2, 't') -> 'locomotion.commands[2].t' (the loader's spelling)."""
    out = ""
    for p in path:
        if p == "_tag":
            break
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def mutations(value) -> st.SearchStrategy:
    if isinstance(value, bool):
        return st.sampled_from(["maybe", 2.5, [True]])
    if isinstance(value, (int, float)):
        v = float(value)
        return st.sampled_from(
            [-abs(v) - 1.0, 0.0, math.nan, math.inf, 1e9, 0.5, "abc", [v], {"x": v}]
        )
    if isinstance(value, str):
        if value.startswith("!"):  # a tag: another type
            return st.sampled_from(["!NoSuchType", "!Wbc", "!JointPd"])
        return st.sampled_from(["no_such_name", "", 1.0, [value]])
    if isinstance(value, list):
        options = ["abc", {"x": 1.0}, []]
        if value:
            options += [value[:-1], value + value[-1:], list(reversed(value)), [value[0]] * 7]
        return st.sampled_from(options)
    if isinstance(value, dict):
        return st.sampled_from(
            ["abc", [1.0], {"no_such_field": 1.0}, {**value, "no_such_field": 1.0}]
        )
    return st.just("abc")


def replace(tree, path, value):
    node = tree
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value


def rename_key(tree, path, new):
    node = tree
    for p in path[:-1]:
        node = node[p]
    node[new] = node.pop(path[-1])


@st.composite
def mutants(draw):
    """(scenario name, mutated raw tree, mutated field name)."""
    name = draw(st.sampled_from(sorted(SHIPPED)))
    raw = yaml_load(filename=str(SHIPPED[name]))
    path, value = draw(st.sampled_from(list(leaves(raw))))
    if (
        isinstance(path[-1], str)
        and path[-1] != "_tag"
        and draw(st.booleans())
        and draw(st.booleans())
    ):
        rename_key(
            raw, path, path[-1] + "_typo"
        )  # an unknown field, or an unknown name in a mapping
        return name, raw, field_name(path[:-1] + (path[-1] + "_typo",))
    replace(raw, path, draw(mutations(value)))
    return name, raw, field_name(path)


def names_the_field(message: str, source: str, mutated: str) -> bool:
    """The message is `source: field: why` with field the mutated one, an ancestor, a descendant
    or a sibling (a cross-field rule such as deadband <= threshold names one of the pair)."""
    prefix = f"{source}: "
    if not message.startswith(prefix):
        return False
    reported = message[len(prefix) :].split(": ", 1)[0]
    if reported == "scenario":  # the whole file (an empty or non-mapping document)
        return "." not in mutated and "[" not in mutated

    def parent(f: str) -> str:
        return re.sub(r"(\.[^.\[\]]+|\[\d+\])$", "", f)

    return (
        reported == mutated
        or mutated.startswith(reported)
        or reported.startswith(mutated)
        or parent(reported) == parent(mutated)
        or _mentions(message, mutated)
    )


def _mentions(message: str, mutated: str) -> bool:
    """A cross-reference: the problem's text names the mutated field's block (`controller: !Wbc`,
    "no scene object named 'box'" for a renamed `scene_objects[0].name`)."""
    why = message.split(": ", 2)[-1]
    top = re.split(r"[.\[]", mutated)[0]
    return top in why or top.replace("_", " ").rstrip("s") in why


def write(tmp_path, name: str, raw) -> str:
    path = tmp_path / f"{name}_mutant.yaml"
    path.write_text(yaml_dump(raw))
    return str(path)


def check_loads_or_one_line(source: str, mutated: str) -> bool:
    """True if it loads; else the error is one line that names the file and the field."""
    try:
        load_scenario(source)
    except ScenarioError as e:
        message = str(e)
        assert "\n" not in message, message
        assert names_the_field(message, source, mutated), f"{mutated!r} not named in: {message}"
        return False
    return True


def check_runs_or_exit_2(source: str, mutated: str) -> None:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["run", source, "--duration", RUN_S])  # any exception fails the test
    message = err.getvalue().strip()
    assert code in (0, 2), (code, message)
    if code == 2:
        assert "\n" not in message, message
        assert names_the_field(message.removeprefix("alma: "), source, mutated), (
            f"{mutated!r}: {message}"
        )


SETTINGS = dict(
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


@settings(max_examples=300, **SETTINGS)
@given(mutant=mutants())
def test_every_mutant_loads_or_is_one_line_naming_the_field(tmp_path, mutant):
    name, raw, mutated = mutant
    check_loads_or_one_line(write(tmp_path, name, raw), mutated)


def loads_and_runs_or_exits_2(tmp_path, mutant) -> None:
    name, raw, mutated = mutant
    source = write(tmp_path, name, raw)
    if check_loads_or_one_line(source, mutated):
        check_runs_or_exit_2(source, mutated)


@settings(max_examples=12, **SETTINGS)
@given(mutant=mutants())
def test_every_mutant_that_loads_runs_or_exits_2(tmp_path, mutant):
    loads_and_runs_or_exits_2(tmp_path, mutant)


@pytest.mark.slow
@settings(max_examples=150, **SETTINGS)
@given(mutant=mutants())
def test_every_mutant_that_loads_runs_or_exits_2_long(tmp_path, mutant):
    loads_and_runs_or_exits_2(tmp_path, mutant)


@pytest.mark.parametrize(
    "text, field",
    [
        ("locomotion: {gait: gallop}\ncontroller: !Wbc {}\n", "locomotion.gait"),
        ("controller: !Wbc {levels: [[eom, no_such_task]]}\n", "controller.levels[0][1]"),
        ("pushes: [{t: 1.0, force: [10.0, 0.0]}]\n", "pushes[0].force"),
        ("controller: abc\n", "controller"),
        (
            "locomotion: {gait: trot, commands: [{t: 2.0}, {t: 1.0}]}\ncontroller: !Wbc {}\n",
            "locomotion.commands",
        ),
        (
            "controller: !Wbc {gains: {com_xy: {kp: [1.0, 2.0, 3.0]}}}\n",
            "controller.gains.com_xy.kp",
        ),
    ],
)
def test_the_issues_examples_are_one_line_naming_the_field(tmp_path, text, field):
    """The three mistakes the issue tried, and their kin: one line, the file, the field."""
    path = tmp_path / "mine.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as e:
        load_scenario(str(path))
    assert str(e.value).startswith(f"{path}: {field}: "), str(e.value)


def test_an_experiment_script_says_a_scenario_mistake_in_one_line(tmp_path, capsys):
    from experiments.door import main as door

    path = tmp_path / "mine.yaml"
    path.write_text("locomotion: {gait: gallop}\ncontroller: !Wbc {}\n")
    assert door(["--scenario", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    known = "stand, static_walk, trot, pace, running_trot, pronk"
    assert err == f"door: {path}: locomotion.gait: unknown gait 'gallop' (known: {known})"
