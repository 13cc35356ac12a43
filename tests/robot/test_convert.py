"""The converter: cached, rebuilt when missing, only primitives for collision, 18 transmissions."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

from alma.robot.convert import MODEL_NAME, ensure_model


def test_generated_urdf_has_no_mesh_collisions_and_gltf_visuals(robot):
    _, _, model = robot
    root = ET.parse(model.urdf).getroot()
    assert not [c for c in root.iter("collision") if c.find("geometry/mesh") is not None]
    visuals = [m.get("filename") for m in root.iter("mesh")]
    assert visuals and all(v.endswith(".gltf") for v in visuals)
    for v in set(visuals):
        assert (model.urdf.parent / v).is_file()
    assert len(root.findall("transmission")) == 18
    pads = [c for c in root.iter("collision") if c.get("name") == "gripper_pad"]
    assert len(pads) == 1
    feet = [l for l in root.findall("link") if l.get("name") in model.foot_frames.values()]
    assert all(l.find("collision/geometry/sphere") is not None for l in feet)


def test_manifest_records_the_fixes(robot):
    _, _, model = robot
    manifest = json.loads((model.urdf.parent / "manifest.json").read_text())
    fixes = "\n".join(manifest["fixes"])
    assert "link base: invalid inertia" in fixes
    assert "material 'carbon_fiber'" in fixes
    assert manifest["upstream"].startswith("example-robot-data")


def test_cache_is_reused_and_rebuilt_when_missing(tmp_path, robot):
    # Warm cache: same file, not rewritten.
    _, _, model = robot
    first = ensure_model()
    mtime = first.stat().st_mtime_ns
    assert ensure_model() == first and first.stat().st_mtime_ns == mtime
    # Empty cache folder: converted from the upstream package, offline.
    urdf = ensure_model(cache_dir=tmp_path)
    assert urdf == tmp_path / MODEL_NAME / f"{MODEL_NAME}.urdf" and urdf.is_file()
    assert urdf.read_text() == first.read_text()
    meshes = sorted(p.name for p in (tmp_path / MODEL_NAME).rglob("*.gltf"))
    assert len(meshes) == 20
