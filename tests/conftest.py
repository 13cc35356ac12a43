"""Shared fixtures. Long experiment runs are marked `slow`: `make test` runs their short
form; `pytest --run-slow` (`make test-all`) runs the full form too."""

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


def pytest_collection_modifyitems(config, items):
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
