"""`diagrams/` holds each shipped scenario's diagram; this fails when they are stale."""

from __future__ import annotations

from pathlib import Path

import pytest

from alma.diagram import build
from alma.scenario import load_scenario, shipped_scenarios
from alma.viz.diagram_export import diagram_dot

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"


@pytest.mark.parametrize("name", sorted(shipped_scenarios()))
def test_committed_diagram_is_current(name):
    committed = DIAGRAMS / f"{name}.dot"
    assert committed.is_file(), f"missing {committed}; run `make diagrams`"
    assert (DIAGRAMS / f"{name}.svg").is_file()
    current = diagram_dot(build(load_scenario(name)).diagram)
    assert current == committed.read_text(), f"{committed} is stale; run `make diagrams`"


def test_alma_diagram_writes_dot_and_svg(tmp_path):
    from alma.cli import main

    assert main(["diagram", "stand", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "stand.dot").read_text() == (DIAGRAMS / "stand.dot").read_text()
    svg = (tmp_path / "stand.svg").read_text()
    assert svg.lstrip().startswith("<?xml") and "joint_pd_controller" in svg
