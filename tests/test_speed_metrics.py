"""`joint_speed_limit_violations` and `max_joint_speed_ratio` (alma/metrics/state.py): judged on
the state samples against the description's v_lim, per (sample, joint)."""

from __future__ import annotations

import numpy as np
import pytest

from alma.metrics.state import joint_speed_metrics
from alma.robot.model import load_robot_model


def test_counts_and_ratio_on_the_joint_velocities():
    _, _, m = load_robot_model()
    T = 5
    x = np.zeros((m.nq + m.nv, T))
    x[0] = 1.0
    arm0 = m.nq + m.v_start[m.arm_joints[0]]
    lim0 = m.v_limit[m.joint_names.index(m.arm_joints[0])]
    x[arm0, 1] = 0.99 * lim0
    x[arm0, 2] = -1.5 * lim0  # over, either sign
    x[arm0, 3] = np.nan  # not judged
    x[m.nq + 3, 4] = 100.0  # a base velocity: no joint limit
    leg = m.nq + m.v_start[m.leg_joints["LF"][0]]
    x[leg, 4] = 16.0  # the legs' 15 rad/s
    out = joint_speed_metrics(m, x)
    assert out["joint_speed_limit_violations"] == 2
    assert out["max_joint_speed_ratio"] == pytest.approx(1.5)
    low = joint_speed_metrics(m, x[:, :2])
    assert low["joint_speed_limit_violations"] == 0
    assert low["max_joint_speed_ratio"] == pytest.approx(0.99)
    assert np.allclose(
        m.v_limit[[m.joint_names.index(j) for j in m.arm_joints]][:1], 0.63, atol=0.005
    )
