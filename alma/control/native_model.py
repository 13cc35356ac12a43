"""The compiled core's robot model: Pinocchio on the very URDF the Drake plant loads.

`robot_index(model)` gives the names and Drake indices the core needs (from `RobotModel`:
joint order of q_j, q̇_j and τ, limb columns in u, frames, limits); the core maps them to
Pinocchio's own q, v orders (`Model.pin_q`, `pin_v`). `scaled_urdf(path, scales)` is the
controller's deliberately wrong model (`model_mass_error`): Drake's `SetMass` keeps a body's
unit inertia, so mass and rotational inertia scale together; the links are scaled in the
URDF text before Pinocchio merges fixed-joint links into their parents, which keeps the merged
inertias exact.
"""

from __future__ import annotations

import importlib.util
import os
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from alma.robot.model import RobotModel


def robot_index(model: RobotModel) -> dict:
    """What `alma._native.Model` and `WholeBodyCore` take about the robot (names, Drake orders)."""
    names = list(model.joint_names)
    limb_cols = [[model.v_start[j] for j in model.leg_joints[leg]] for leg in model.legs]
    limb_cols.append([model.v_start[j] for j in model.arm_joints])
    return {
        "joint_names": names,
        "drake_q": [model.q_start[j] for j in names],
        "drake_v": [model.v_start[j] for j in names],
        "actuator": [model.actuator_index[j] for j in names],
        "legs": list(model.legs),
        "foot_frames": [model.foot_frames[leg] for leg in model.legs],
        "foot_sphere_center": [float(x) for x in model.foot_sphere_center],
        "gripper_frame": model.gripper_frame,
        "shoulder_frame": model.shoulder_frame,
        "base_body": model.base_body,
        "limb_cols": limb_cols,
        "effort_limit": [float(x) for x in model.effort_limit],
        "velocity_limit": [float(x) for x in model.v_limit],
        "q_nominal_joints": [float(x) for x in model.nominal_joint_positions],
        "nq": int(model.nq),
        "nv": int(model.nv),
    }


def scaled_urdf(urdf: Path, scales: dict | None) -> str:
    """The URDF's text with each named link's mass and inertia tensor multiplied by its factor,
    without visual and collision elements (the controller's model is inertial only; urdfdom
    does not know Drake's geometry extensions)."""
    root = ET.fromstring(Path(urdf).read_text())
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    scales = scales or {}
    seen = set()
    for link in root.iter("link"):
        s = scales.get(link.get("name"))
        inertial = link.find("inertial")
        if s is None or inertial is None:
            continue
        if not (np.isfinite(s) and s > 0):
            raise ValueError(
                f"mass scale of body {link.get('name')!r} must be finite and > 0, got {s!r}"
            )
        mass = inertial.find("mass")
        mass.set("value", repr(float(mass.get("value")) * float(s)))
        inertia = inertial.find("inertia")
        if inertia is not None:
            for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                if inertia.get(key) is not None:
                    inertia.set(key, repr(float(inertia.get(key)) * float(s)))
        seen.add(link.get("name"))
    missing = set(scales) - seen
    if missing:
        raise ValueError(f"mass scales for links the URDF has no inertia for: {sorted(missing)}")
    return ET.tostring(root, encoding="unicode")


def load_native():
    """The extension module `alma._native`; from the folder `$ALMA_NATIVE_PATH` when set (the
    sanitizer build of `make test-asan`), else the installed one."""
    if "alma._native" in sys.modules:
        return sys.modules["alma._native"]
    folder = os.environ.get("ALMA_NATIVE_PATH")
    if folder:
        paths = sorted(Path(folder).glob("_native*.so"))
        if not paths:
            raise ImportError(f"ALMA_NATIVE_PATH={folder}: no _native*.so there")
        spec = importlib.util.spec_from_file_location("alma._native", paths[0])
        module = importlib.util.module_from_spec(spec)
        sys.modules["alma._native"] = module
        spec.loader.exec_module(module)
        return module
    from alma import _native  # (the compiled extension, loaded when a native backend is built)

    return _native


def native_model(model: RobotModel, scales: dict | None = None):
    """`alma._native.Model` of the robot (optionally with scaled link masses)."""
    return load_native().Model(scaled_urdf(model.urdf, scales), robot_index(model))
