"""The manipulation scenario blocks load from YAML and build their systems."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed
from pydrake.math import RigidTransform

from alma.manipulation.config import ContactEstimationConfig, GripperReferenceConfig
from alma.manipulation.pose_integration import FRAME_B

GRIPPER_YAML = """
frame: B
waypoints_frame: B
waypoints:
  - {t: 3.0, xyz: [0.2, 0, -0.3], rpy_deg: [0, 30, 0]}
  - {t: 1.0}
"""


def test_gripper_block_loads_and_builds_its_trajectory():
    config = yaml_load_typed(schema=GripperReferenceConfig, data=GRIPPER_YAML)
    traj = config.trajectory()
    assert traj.frame == FRAME_B and traj.relative
    assert (traj.start_time, traj.end_time) == (1.0, 3.0)  # sorted by time
    np.testing.assert_allclose(
        traj.evaluate(3.0, anchor=RigidTransform()).X.translation(), [0.2, 0, -0.3]
    )
    system = config.make(400.0)
    assert system.dt == pytest.approx(0.0025)
    assert GripperReferenceConfig().trajectory() is None
    with pytest.raises(ValueError, match="'I' .*'B'"):
        GripperReferenceConfig(frame="W").make(400.0)


def test_contact_estimation_block_defaults_to_the_plant_rate():
    config = yaml_load_typed(schema=ContactEstimationConfig, data="{gain: 100.0}")
    assert config.make(0.001).dt == pytest.approx(0.001)
    assert ContactEstimationConfig(rate_hz=400.0).make(0.001).dt == pytest.approx(0.0025)
    with pytest.raises(ValueError, match="K_O Δt"):
        ContactEstimationConfig(gain=2000.0).make(0.001)
