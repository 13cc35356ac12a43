"""The simulated human: the hand's path and the arm's force law, and its LeafSystem in the diagram."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from alma.manipulation.human import HumanPull, PathPoint, hand_offset, pull_force
from alma.manipulation.scene_models import with_mass

PATH = [PathPoint(1.0, [0.0, 0.0]), PathPoint(3.0, [1.0, 0.0]), PathPoint(5.0, [1.0, 2.0])]


def test_hand_path_is_piecewise_linear_in_time_and_held_at_the_ends():
    for t, p, v in (
        (0.0, [0, 0], [0, 0]),
        (2.0, [0.5, 0], [0.5, 0]),
        (4.0, [1, 1], [0, 1]),
        (9.0, [1, 2], [0, 0]),
    ):
        offset, vel = hand_offset(PATH, t)
        np.testing.assert_allclose(offset, p)
        np.testing.assert_allclose(vel, v)
    np.testing.assert_array_equal(hand_offset([], 3.0)[0], np.zeros(2))


def test_pull_is_a_horizontal_spring_damper_limited_in_magnitude():
    f = pull_force(
        [1.0, 0.0, 5.0], [0.1, 0.0, 0.0], [0.9, 0.0, 0.0], [0.0, 0.0, 0.0], 200.0, 30.0, 60.0
    )
    np.testing.assert_allclose(f, [200 * 0.1 + 30 * 0.1, 0.0, 0.0])  # z ignored
    f = pull_force([3.0, 4.0, 0.0], [0, 0, 0], [0, 0, 0], [0, 0, 0], 200.0, 0.0, 60.0)
    assert np.linalg.norm(f) == pytest.approx(60.0)
    np.testing.assert_allclose(f[:2] / 60.0, [0.6, 0.8])


def test_human_settings_are_checked():
    assert HumanPull(path=PATH).problems() == []
    bad = HumanPull(grip_point=[0, 0], path=[PathPoint(2.0), PathPoint(1.0)], stiffness=0.0)
    assert [k for k, _ in bad.problems()] == ["grip_point", "path", "stiffness"]


def test_mass_override_scales_the_first_link():
    text = (Path(__file__).resolve().parents[2] / "models" / "box.sdf").read_text()
    heavier = with_mass(text, 6.6)
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(0.0)
    Parser(plant).AddModelsFromString(heavier, "sdf")
    plant.Finalize()
    body = plant.GetBodyByName("box")
    assert body.default_mass() == pytest.approx(6.6)
    # twice the mass, the same shape: twice the inertia of models/box.sdf
    np.testing.assert_allclose(
        body.default_rotational_inertia().get_moments(), 2 * np.array([0.022, 0.03575, 0.03575])
    )
    with pytest.raises(ValueError, match="> 0"):
        with_mass(text, 0.0)
