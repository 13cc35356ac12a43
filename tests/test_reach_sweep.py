"""The reach sweep's targets: on the ground circle around the robot, at their azimuths."""

from __future__ import annotations

import math

import numpy as np
import pytest

from experiments.reach_sweep import HOLD_S, MOVE_S, initial_gripper_and_base, target_scenario


@pytest.mark.parametrize("azimuth", [0, 45, 90, 135, 180, 225, 270, 315])
def test_each_target_lies_on_the_circle_at_its_azimuth(azimuth):
    s = target_scenario(azimuth, radius=0.95, height=0.05)
    p_G, p_B = initial_gripper_and_base()
    start, arrive, leave = s.references.gripper_waypoints
    target = p_G + np.asarray(arrive.xyz)
    assert arrive.xyz == leave.xyz and start.xyz == [0.0, 0.0, 0.0]
    assert (arrive.t, leave.t, s.duration) == (MOVE_S, MOVE_S + HOLD_S, MOVE_S + HOLD_S)
    assert target[2] == pytest.approx(0.05, abs=1e-12)
    assert math.hypot(*(target - p_B)[:2]) == pytest.approx(0.95, abs=1e-12)
    heading = math.degrees(math.atan2(*(target - p_B)[1::-1]))
    assert (heading - azimuth + 180) % 360 - 180 == pytest.approx(0.0, abs=1e-9)
    assert arrive.rpy_deg == [0.0, 90.0, float(azimuth)]  # pointing down, turned with the azimuth
