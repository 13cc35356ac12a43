"""The house rules, checked on the source tree (issue 13):

- no import cycle between alma's modules (imports at any depth count);
- dependencies point one way: `alma.station` (the simulator side included) and `alma.control`
  never import a behaviour (`alma.manipulation`, `alma.planning`), directly or through any
  module they import (imports under `if TYPE_CHECKING:` are types alone and do not count);
- imports inside functions only for optional dependencies, each commented;
- every package under alma/ is in the README's Layout section, which is generated from the tree;
- no file over 450 lines;
- one build parses the robot's URDF into the controller's model once (`test_one_parse_per_build`).
"""

from __future__ import annotations

import ast
import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ALMA = ROOT / "alma"
GENERATED = ("lcmtypes",)  # lcm-gen output
MAX_LINES = 450
BEHAVIOURS = ("alma.manipulation", "alma.planning")
INNER_IMPORT_EXEMPT: tuple = ()  # (none: alma/control/ and bench/loop.py follow the rule too)
LONG_EXEMPT: tuple = ()  # (none: the numpy EKF is split into state_estimator + stance_update)


def _modules() -> dict[str, Path]:
    out = {}
    for path in ALMA.rglob("*.py"):
        if any(g in path.parts for g in GENERATED):
            continue
        parts = path.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


MODULES = _modules()


def _resolve(name: str) -> str | None:
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _type_checking(node: ast.AST) -> bool:
    t = node.test if isinstance(node, ast.If) else None
    return (
        isinstance(t, ast.Name)
        and t.id == "TYPE_CHECKING"
        or (isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING")
    )


def _runtime_nodes(tree: ast.AST):
    """Every node of `tree` but those under `if TYPE_CHECKING:` (annotations' imports)."""
    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        children = list(ast.iter_child_nodes(node))
        if _type_checking(node):
            children = [c for c in children if c not in node.body]
        stack.extend(children)


def _imports(path: Path) -> list[tuple[ast.stmt, list[str]]]:
    """(statement, alma modules it imports) for every import statement of the file that runs
    (not those under `if TYPE_CHECKING:`)."""
    out = []
    for node in _runtime_nodes(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        out.append((node, [m for m in (_resolve(n) for n in names if n.startswith("alma")) if m]))
    return out


def _graph() -> dict[str, set[str]]:
    return {m: {t for _, ts in _imports(p) for t in ts if t != m} for m, p in MODULES.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index, low, on, stack, out, counter = {}, {}, set(), [], [], [0]

    def visit(root):
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycles():
    assert _cycles(_graph()) == []


def _reached(graph: dict[str, set[str]], root: str) -> dict[str, str]:
    """Every module `root` imports at any depth -> the module that imports it on one path."""
    via, stack = {}, [root]
    while stack:
        v = stack.pop()
        for w in sorted(graph[v]):
            if w not in via and w != root:
                via[w] = v
                stack.append(w)
    return via


def _path(via: dict[str, str], root: str, target: str) -> str:
    chain = [target]
    while chain[-1] != root:
        chain.append(via[chain[-1]])
    return " -> ".join(reversed(chain))


def _behaviour_imports(graph: dict[str, set[str]]) -> list[str]:
    out = []
    for m in sorted(graph):
        if m.startswith(("alma.station", "alma.control")):
            via = _reached(graph, m)
            out += [_path(via, m, t) for t in sorted(via) if t.startswith(BEHAVIOURS)][:1]
    return out


def test_the_layering_check_follows_indirect_imports():
    graph = {
        "alma.station.x": {"alma.scenario"},
        "alma.scenario": {"alma.manipulation.config"},
        "alma.manipulation.config": set(),
    }
    assert _behaviour_imports(graph) == [
        "alma.station.x -> alma.scenario -> alma.manipulation.config"
    ]
    tree = ast.parse("if TYPE_CHECKING:\n    import alma.scenario\nimport alma.robot\n")
    assert [n.names[0].name for n in _runtime_nodes(tree) if isinstance(n, ast.Import)] == [
        "alma.robot"
    ]


def test_station_and_control_import_no_behaviour():
    """Directly or through any module they import (e.g. `alma.scenario`, whose schema holds
    the behaviours' config blocks)."""
    assert _behaviour_imports(_graph()) == []


def test_imports_inside_functions_are_optional_dependencies_and_commented():
    bad = []
    for path in MODULES.values():
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith(INNER_IMPORT_EXEMPT):
            continue
        lines = path.read_text().splitlines()
        tree = ast.parse(path.read_text())
        for fn in ast.walk(tree):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(fn):
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    line = lines[node.lineno - 1]
                    if "#" not in line and "#" not in lines[node.lineno - 2]:
                        bad.append(f"{rel}:{node.lineno}: {line.strip()}")
    assert bad == [], (
        "function-level imports without a comment saying why (optional dependency):\n"
        + "\n".join(bad)
    )


def test_no_file_over_450_lines():
    long = []
    for path in (
        list(ALMA.rglob("*.py"))
        + list((ROOT / "tests").rglob("*.py"))
        + list((ROOT / "experiments").rglob("*.py"))
    ):
        if any(g in path.parts for g in GENERATED):
            continue
        n = len(path.read_text().splitlines())
        if n > MAX_LINES and path.relative_to(ROOT).as_posix() not in LONG_EXEMPT:
            long.append(f"{path.relative_to(ROOT)}: {n} lines")
    assert long == []


def _readme_layout():
    spec = importlib.util.spec_from_file_location(
        "readme_layout", ROOT / "scripts" / "readme_layout.py"
    )
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("readme_layout", mod)
    spec.loader.exec_module(mod)
    return mod


def test_every_package_is_in_the_readme_layout_and_it_is_current():
    layout = _readme_layout()
    readme = (ROOT / "README.md").read_text()
    section = readme.partition(layout.BEGIN)[2].partition(layout.END)[0]
    names = [
        line.split()[0]
        for line in section.splitlines()
        if line.strip() and not line.startswith("```")
    ]
    for pkg in layout.packages():
        assert pkg.name + "/" in names, (
            f"alma/{pkg.relative_to(ALMA).as_posix()} is missing from the README's Layout"
        )
    assert layout.readme_with_layout(readme) == readme, (
        "run `python scripts/readme_layout.py --write`"
    )


def test_the_layout_check_fails_on_a_missing_package(tmp_path):
    layout = _readme_layout()
    fake = tmp_path / "alma"
    (fake / "newroom").mkdir(parents=True)
    (fake / "newroom" / "__init__.py").write_text('"""A room nobody documented."""\n')
    assert [p.name for p in layout.packages(fake)] == ["newroom"]
    readme = (ROOT / "README.md").read_text()
    assert "newroom/" not in readme.partition(layout.BEGIN)[2].partition(layout.END)[0]


@pytest.fixture
def count_parses(monkeypatch):
    """The plants the robot's URDF is parsed into (every parse goes through `alma.robot.model`'s
    `Parser`, in `add_robot`)."""
    import alma.robot.model as model

    plants = []
    real = model.Parser

    def counting(plant, *args, **kwargs):
        plants.append(plant)
        return real(plant, *args, **kwargs)

    monkeypatch.setattr(model, "Parser", counting)
    return plants


@pytest.mark.parametrize("name", ["door", "payload_human"])
def test_one_build_parses_the_robot_once_for_the_controller_side(name, count_parses):
    """One `RobotModel` per diagram: every controller-side system (WBC, planner, references,
    estimators, behaviours) shares the one parse of the robot alone; the simulated world parses
    it once more, into the scene's plant (sim only)."""
    from alma.diagram import build
    from alma.robot.model import load_robot_model
    from alma.scenario import load_scenario

    scenario = load_scenario(name)
    load_robot_model.cache_clear()
    built = build(scenario)
    world = [p for p in count_parses if p is built.station.plant]
    assert len(world) == 1
    assert len(count_parses) - len(world) == 1


def test_an_lcm_build_parses_the_robot_once(count_parses):
    """The lcm station has no simulated world: the controller side's one parse only."""
    from alma.diagram import build
    from alma.robot.model import load_robot_model
    from alma.scenario import load_scenario

    load_robot_model.cache_clear()
    build(load_scenario("trot"), backend="lcm", lcm=_offline_lcm())
    assert len(count_parses) == 1


def _offline_lcm():
    from alma.station.lcm.station import offline_lcm

    return offline_lcm("memq://")
