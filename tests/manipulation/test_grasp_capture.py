"""The closing gripper's capture (`GraspMonitor._close`) as a state machine, with the plant's
frames and the capture spring replaced by fakes: ramp, weld on convergence, let go of a handle that got
away, weld after the timeout only inside the capture region."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from alma.manipulation.grasp import CAPTURE, GraspEvents, GraspMonitor, GraspSpec


class Frame:  # G's pose in the object's frame, set by the test
    X = RigidTransform()

    def CalcPose(self, ctx, other):
        return Frame.X


class Capture:  # the GraspCapture system: records the scales set
    def __init__(self):
        self.k = []

    def GetMyMutableContextFromRoot(self, root):
        return None

    def set_scale(self, ctx, k, scale):
        self.k.append(float(scale) * CAPTURE.force_stiffness)


class Plant:
    def __init__(self):
        self.active = False

    def gravity_field(self):
        return type("G", (), {"gravity_vector": lambda self: np.array([0, 0, -9.81])})()

    def GetMyMutableContextFromRoot(self, ctx):
        return None

    def SetConstraintActiveStatus(self, ctx, cid, active):
        self.active = active


def monitor():
    bushing, plant = Capture(), Plant()
    spec = GraspSpec(
        "door",
        0,
        Frame(),
        Frame(),
        None,
        None,
        engage_distance=0.01,
        engage_angle=0.1,
        capture=(bushing, 0),
    )
    m = GraspMonitor(plant, [spec])
    m._simulator = type("S", (), {"get_mutable_context": lambda self: None})()
    return m, spec, bushing, plant, GraspEvents()


def at(d: float, angle: float = 0.0):
    Frame.X = RigidTransform(RotationMatrix.MakeZRotation(angle), [d, 0.0, 0.0])


def test_captures_within_the_region_ramps_in_and_welds_once_converged():
    m, spec, bushing, plant, ev = monitor()
    at(0.02)
    m._close(None, spec, ev, 0.0)
    assert not ev.log and not bushing.k  # outside the capture region: nothing
    at(0.008)
    m._close(None, spec, ev, 1.0)
    m._close(None, spec, ev, 1.1)
    assert [e[1] for e in ev.log] == ["capturing"] and not plant.active
    assert bushing.k[-1] == pytest.approx(0.5 * CAPTURE.force_stiffness)  # half way up the ramp
    at(0.0005, 0.002)
    m._close(None, spec, ev, 1.25)
    assert (
        plant.active and ev.engaged_at == 1.25 and bushing.k[-1] == 0.0
    )  # welded, the spring slack


def test_a_handle_that_gets_away_is_let_go_and_captured_afresh():
    m, spec, bushing, plant, ev = monitor()
    at(0.008)
    m._close(None, spec, ev, 1.0)
    at(0.025)
    m._close(None, spec, ev, 1.05)
    assert (
        [e[1] for e in ev.log] == ["capturing", "capture lost"]
        and bushing.k[-1] == 0.0
        and not plant.active
    )
    at(0.006)
    m._close(None, spec, ev, 2.0)
    assert ev.log[-1][1] == "capturing" and ev.log[-1][0] == 2.0


def test_after_the_timeout_it_welds_only_inside_the_capture_region():
    m, spec, bushing, plant, ev = monitor()
    at(0.008)
    m._close(None, spec, ev, 1.0)
    at(0.004)  # converging slowly (an arm that resists), inside the region
    m._close(None, spec, ev, 1.0 + CAPTURE.timeout_s)
    assert plant.active and ev.log[-1][1] == "engaged"
    m, spec, bushing, plant, ev = monitor()
    at(0.008)
    m._close(None, spec, ev, 1.0)
    at(0.015)  # outside the region (but within twice it)
    m._close(None, spec, ev, 1.0 + CAPTURE.timeout_s)
    assert not plant.active and ev.log[-1][1] == "capture lost"
