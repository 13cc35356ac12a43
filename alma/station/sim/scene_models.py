"""Model text for scene objects whose scenario entry changes the model: a parametric door
(`door:`) or a mass override (`mass_kg:`). Everything else is parsed from its file as is."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from alma.station.sim.door_model import door_sdf


def needs_generated_model(obj) -> bool:
    return obj.door is not None or obj.mass_kg > 0


def scene_object_sdf(obj, path: Path) -> str:
    """The SDFormat text for `obj` (a `SceneObject`) whose file is `path`."""
    if obj.door is not None:
        return door_sdf(obj.door)
    return with_mass(path.read_text(), obj.mass_kg)


def with_mass(sdf_text: str, mass: float) -> str:
    """The model with its first link's mass set to `mass` and its inertia scaled alike (the same
    shape, uniformly denser or lighter)."""
    if not mass > 0:
        raise ValueError(f"mass_kg must be > 0, got {mass}")
    root = ET.fromstring(sdf_text)
    link = root.find(".//link")
    m = None if link is None else link.find("inertial/mass")
    if m is None:
        raise ValueError("mass_kg: the model's first link has no <inertial><mass>")
    ratio = mass / float(m.text)
    m.text = f"{mass:.9g}"
    inertia = link.find("inertial/inertia")
    if inertia is not None:
        for e in inertia:
            e.text = f"{float(e.text) * ratio:.9g}"
    return ET.tostring(root, encoding="unicode")
