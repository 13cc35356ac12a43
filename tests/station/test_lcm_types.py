"""The LCM message types: the committed Python is what lcm-gen makes of the .lcm files, the
types round-trip, and lcm-spy's class discovery finds the Java classes built from them."""

from __future__ import annotations

import shutil
import subprocess

import pytest

from alma.station import lcmtypes
from alma.station.lcmtypes import controller_status_t, joint_command_t, robot_state_t


def test_committed_python_is_what_lcm_gen_makes(tmp_path):
    lcmtypes.generate(tmp_path)
    fresh = {p.name: p.read_text() for p in (tmp_path / lcmtypes.PACKAGE).glob("*.py")}
    committed = {
        p.name: p.read_text() for p in (lcmtypes.LCMTYPES_DIR / lcmtypes.PACKAGE).glob("*.py")
    }
    assert set(fresh) == {
        "__init__.py",
        "robot_state_t.py",
        "joint_command_t.py",
        "controller_status_t.py",
    }
    assert fresh.keys() == committed.keys(), "the generated files changed: run `make lcmtypes`"
    for name, text in fresh.items():
        assert committed[name] == text, f"alma_lcmt/{name} is stale: run `make lcmtypes`"


def test_types_round_trip_with_named_arrays():
    msg = robot_state_t()
    msg.utime, msg.seq = 123_456, 7
    msg.base_orientation = [1.0, 0.0, 0.0, 0.0]
    msg.num_joints = 2
    msg.joint_name = ["b", "a"]
    msg.joint_position, msg.joint_velocity, msg.joint_torque = [1.0, 2.0], [3.0, 4.0], [5.0, 6.0]
    msg.num_feet = 1
    msg.foot_name, msg.foot_contact = ["LF"], [True]
    msg.mode = robot_state_t.MODE_COMMANDED
    back = robot_state_t.decode(msg.encode())
    assert (
        back.utime,
        back.seq,
        list(back.joint_name),
        list(back.joint_torque),
        list(back.foot_contact),
    ) == (123_456, 7, ["b", "a"], [5.0, 6.0], [True])
    for cls in (joint_command_t, controller_status_t):
        assert cls.decode(cls().encode()).utime == 0
    with pytest.raises(ValueError):
        joint_command_t.decode(msg.encode())  # another type's fingerprint


@pytest.mark.skipif(
    shutil.which("javac") is None or shutil.which("java") is None, reason="needs a JDK"
)
def test_lcm_spy_discovers_the_java_classes(tmp_path):
    """What `lcm-spy` does to decode our traffic: find classes by fingerprint on its CLASSPATH."""
    lcm_jar = lcmtypes.lcm_jar()
    lcmtypes.generate(tmp_path / "src", language="java")
    sources = sorted(str(p) for p in (tmp_path / "src").rglob("*.java"))
    subprocess.run(
        ["javac", "-nowarn", "-cp", str(lcm_jar), "-d", str(tmp_path / "classes"), *sources],
        check=True,
        capture_output=True,
    )
    found = subprocess.run(
        ["java", "-cp", f"{lcm_jar}:{tmp_path / 'classes'}", "lcm.util.ClassDiscoverer"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    for name in ("robot_state_t", "joint_command_t", "controller_status_t"):
        assert f"alma_lcmt.{name}" in found
