"""Shared fixtures. Long experiment runs are marked `slow`: `make test` runs their short
form; `pytest --run-slow` (`make test-all`) runs the full form too.

`make test` runs on 2 pytest-xdist workers (`--dist loadgroup`): every test that uses a
module-scoped fixture (other than the cheap ones, `_CHEAP`) is put in one `xdist_group` per
module, and every test of a session-scoped one in one group per fixture, so that the fixture is
computed once, on one worker; the rest is spread test by test. On the workers, the long tests'
modules go first (`_LONG_FIRST`), so that no worker ends the run alone on a long one."""

from __future__ import annotations

import pytest
from hypothesis import settings

# No per-example deadline: these machines are shared and noisy, and a slow example is not a
# wrong one (timings are benchmarks, never test assertions).
settings.register_profile("alma", deadline=None)
settings.load_profile("alma")


def pytest_addoption(parser):
    parser.addoption(
        "--run-slow", action="store_true", help="also run the full-form experiment runs"
    )


# The modules of the longest tests (`pytest --durations=30`), scheduled first: xdist hands out
# the groups largest first, then single tests in collection order.
_LONG_FIRST = (
    "tests/test_experiments.py",
    "tests/test_wbc_scenarios.py",
    "tests/test_soak.py",
    "tests/campaign/test_campaign.py",
    "tests/test_locomotion.py",
    "tests/test_gaits.py",
)

# Fixtures too cheap to be worth a group (computed once per worker instead).
_CHEAP = {"robot", "tmp_path_factory", "worker_id", "testrun_uid"}


def _shared_fixture(item) -> str | None:
    """The group of `item`: its module, if it uses a module-scoped fixture that is not cheap
    (a module's tests share its fixtures: one group each), else a session-scoped one's name."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return None
    session = None
    for name in info.names_closure:
        defs = info.name2fixturedefs.get(name)
        if not defs or name in _CHEAP:
            continue
        if defs[-1].scope == "module":
            return item.module.__name__
        if defs[-1].scope == "session" and session is None:
            session = f"session::{name}"
    return session


def _long_first(item) -> int:
    path = item.nodeid.split("::", 1)[0]
    return _LONG_FIRST.index(path) if path in _LONG_FIRST else len(_LONG_FIRST)


def pytest_collection_modifyitems(config, items):
    if hasattr(config, "workerinput"):  # an xdist worker (a run in-process keeps its order)
        items.sort(key=_long_first)  # (stable: the order within a module is kept)
    for item in items:
        group = _shared_fixture(item)
        if group and not item.get_closest_marker("xdist_group"):
            item.add_marker(pytest.mark.xdist_group(group))
    if config.getoption("--run-slow"):
        return
    skip = pytest.mark.skip(reason="full-form experiment run: use --run-slow (make test-all)")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def robot():
    """(plant, instance, RobotModel) of the converted robot alone."""
    from alma.robot.model import load_robot_model

    return load_robot_model()


@pytest.fixture(scope="session")
def stand_run(tmp_path_factory):
    """The shipped `stand` scenario, 10 s, with replay, metrics and diagram written."""
    from alma.run import RunOptions, run
    from alma.scenario import load_scenario

    out = tmp_path_factory.mktemp("stand")
    result = run(
        load_scenario("stand"),
        RunOptions(record=out / "replay.html", metrics=out / "metrics.json", diagram_dir=out),
    )
    result.out_dir = out
    return result
