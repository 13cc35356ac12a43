"""Upstream ANYmal B + Jaco2 URDF -> Drake-ready URDF, cached on disk.

Kinematics and inertias are kept exactly; only what Drake rejects or what simulation needs is
changed, and every change is recorded in the cache's `manifest.json`:

- physically invalid inertias (the 1e-6 placeholder of link `base`) get their products zeroed;
- a material name defined twice with different colours is renamed at its later definitions;
- visual meshes `.dae` -> decimated glTF (`meshes.py`);
- mesh collision geometry is replaced by capsules along the arm links and a gripper contact
  box; upstream primitive collisions (base box, leg boxes and cylinders, foot spheres) stay;
- every movable joint gets a SimpleTransmission (upstream has only the 6 arm ones), so the
  plant has 18 actuators with the upstream effort limits; transmissions of fixed joints go;
- the finger joints (already fixed upstream) are welded at a closing angle about their axis.

`ensure_model()` rebuilds the cache when it is missing or was made by another converter
version or another upstream version. The build writes to a temporary folder and renames it,
so concurrent processes never see a half-written model.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from alma.robot import meshes
from alma.robot.upstream import Upstream, locate

CONVERTER_VERSION = 3
MODEL_NAME = "anymal_kinova"
DRAKE_NS = "http://drake.mit.edu"


@dataclass(frozen=True)
class ConversionOptions:
    """Modelling choices of the conversion (not upstream facts)."""

    face_fraction: float = 0.1  # visual faces kept per mesh ...
    min_faces: int = 300  # ... but at least this many
    max_faces: int = 9000  # ... and at most this many
    texture_px: int = 512
    arm_capsule_radius: float = 0.04  # Jaco2 links are ~8 cm across
    wrist_capsule_radius: float = 0.035
    gripper_box_size: tuple[float, float, float] = (0.05, 0.07, 0.05)
    finger_close_fraction: float = 0.6  # proximal finger angle, fraction of its upper limit


def default_cache_dir() -> Path:
    """`$ALMA_MODEL_CACHE`, else `models/generated` of a source checkout, else ~/.cache/alma."""
    env = os.environ.get("ALMA_MODEL_CACHE")
    if env:
        return Path(env)
    repo_models = Path(__file__).resolve().parents[2] / "models"
    if repo_models.is_dir() and os.access(repo_models, os.W_OK):
        return repo_models / "generated"
    return Path.home() / ".cache" / "alma"


def _fingerprint(upstream: Upstream, options: ConversionOptions) -> str:
    h = hashlib.sha256()
    h.update(upstream.urdf.read_bytes())
    h.update(json.dumps(asdict(options), sort_keys=True).encode())
    h.update(str(CONVERTER_VERSION).encode())
    for module in (meshes, __import__(__name__, fromlist=["_"])):
        h.update(Path(module.__file__).read_bytes())
    return h.hexdigest()[:16]


def ensure_model(cache_dir: Path | None = None, options: ConversionOptions | None = None) -> Path:
    """Returns the Drake-ready URDF, converting the upstream description if needed."""
    options = options or ConversionOptions()
    upstream = locate()
    cache_dir = Path(cache_dir) if cache_dir else default_cache_dir()
    target = cache_dir / MODEL_NAME
    fingerprint = _fingerprint(upstream, options)
    manifest = target / "manifest.json"
    if manifest.is_file():
        try:
            if json.loads(manifest.read_text()).get("fingerprint") == fingerprint:
                return target / f"{MODEL_NAME}.urdf"
        except (OSError, json.JSONDecodeError):
            pass
    cache_dir.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{MODEL_NAME}-", dir=cache_dir))
    try:
        fixes = convert(upstream, tmp, options)
        (tmp / "manifest.json").write_text(
            json.dumps(
                {
                    "fingerprint": fingerprint,
                    "converter_version": CONVERTER_VERSION,
                    "upstream": f"example-robot-data {upstream.version}",
                    "upstream_urdf": str(upstream.urdf),
                    "options": asdict(options),
                    "fixes": fixes,
                },
                indent=2,
            )
        )
        old = cache_dir / f".{MODEL_NAME}-old-{os.getpid()}"
        if target.exists():
            target.rename(old)
        try:
            tmp.rename(target)
        except OSError:
            # Another process won the race: its model is equally valid.
            if not (target / "manifest.json").is_file():
                raise
        shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return target / f"{MODEL_NAME}.urdf"


def convert(upstream: Upstream, out_dir: Path, options: ConversionOptions) -> list[str]:
    """Writes `out_dir/anymal_kinova.urdf` and `out_dir/meshes/*.gltf`; returns the fixes made."""
    ET.register_namespace("drake", DRAKE_NS)
    tree = ET.parse(upstream.urdf)
    robot = tree.getroot()
    fixes: list[str] = []
    fixes += _fix_inertias(robot)
    fixes += _fix_duplicate_materials(robot)
    fixes += _convert_visual_meshes(robot, upstream, out_dir, options)
    fixes += _replace_mesh_collisions(robot, options)
    fixes += _fix_transmissions(robot)
    fixes += _close_fingers(robot, options)
    ET.indent(tree)
    tree.write(out_dir / f"{MODEL_NAME}.urdf", xml_declaration=True, encoding="utf-8")
    return fixes


def _floats(text: str | None, n: int = 3) -> np.ndarray:
    return np.array([float(x) for x in text.split()]) if text else np.zeros(n)


def _fix_inertias(robot: ET.Element) -> list[str]:
    fixes = []
    for link in robot.findall("link"):
        inertia = link.find("inertial/inertia")
        if inertia is None:
            continue
        k = {
            key: float(inertia.get(key, 0.0)) for key in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
        }
        I = np.array(
            [
                [k["ixx"], k["ixy"], k["ixz"]],
                [k["ixy"], k["iyy"], k["iyz"]],
                [k["ixz"], k["iyz"], k["izz"]],
            ]
        )
        moments = np.linalg.eigvalsh(I)
        triangle = moments[0] + moments[1] >= moments[2] * (1 - 1e-9)
        if moments[0] > 0 and triangle:
            continue
        for key in ("ixy", "ixz", "iyz"):
            inertia.set(key, "0")
        fixes.append(
            f"link {link.get('name')}: invalid inertia (principal {moments.tolist()}), products zeroed"
        )
    return fixes


def _fix_duplicate_materials(robot: ET.Element) -> list[str]:
    fixes, seen = [], {}
    for link in robot.findall("link"):
        for material in link.iter("material"):
            name, color = material.get("name"), material.find("color")
            if color is None:
                continue
            rgba = color.get("rgba")
            if name in seen and seen[name] != rgba:
                new = f"{name}_{link.get('name')}"
                material.set("name", new)
                fixes.append(
                    f"material {name!r} redefined in link {link.get('name')}: renamed {new!r}"
                )
            else:
                seen.setdefault(name, rgba)
    return fixes


def _face_budget(dae: Path, options: ConversionOptions) -> int:
    faces = sum(len(m.faces) for m in meshes.load_dae(dae))
    return int(np.clip(faces * options.face_fraction, options.min_faces, options.max_faces))


def _convert_visual_meshes(robot, upstream: Upstream, out_dir: Path, options) -> list[str]:
    converted: dict[str, str] = {}
    for visual in robot.iter("visual"):
        mesh = visual.find("geometry/mesh")
        if mesh is None:
            continue
        uri = mesh.get("filename")
        if uri not in converted:
            dae = upstream.resolve(uri)
            rel = Path("meshes") / Path(
                uri[len("package://example-robot-data/robots/") :]
            ).with_suffix(".gltf")
            meshes.convert_dae_to_gltf(
                dae, out_dir / rel, _face_budget(dae, options), options.texture_px
            )
            converted[uri] = rel.as_posix()
        mesh.set("filename", converted[uri])
        # The glTF carries the upstream mesh colours; a URDF colour would override them.
        material = visual.find("material")
        if material is not None:
            visual.remove(material)
    return [f"{len(converted)} visual meshes converted .dae -> decimated .gltf"]


def _child_joint_offsets(robot: ET.Element) -> dict[str, list[np.ndarray]]:
    """Per link, the origins (in the link frame) of its child joints."""
    out: dict[str, list[np.ndarray]] = {}
    for joint in robot.findall("joint"):
        origin = joint.find("origin")
        xyz = _floats(origin.get("xyz") if origin is not None else None)
        out.setdefault(joint.find("parent").get("link"), []).append(xyz)
    return out


def _capsule_between(a: np.ndarray, b: np.ndarray, radius: float) -> ET.Element:
    """A collision capsule whose axis runs from a to b (link frame)."""
    from pydrake.math import RollPitchYaw, RotationMatrix

    d = b - a
    R = RotationMatrix.MakeFromOneVector(d, 2)
    rpy = RollPitchYaw(R).vector()
    collision = ET.Element("collision", name="capsule")
    ET.SubElement(
        collision,
        "origin",
        xyz=" ".join(f"{x:.6g}" for x in (a + b) / 2),
        rpy=" ".join(f"{x:.9g}" for x in rpy),
    )
    geometry = ET.SubElement(collision, "geometry")
    ET.SubElement(
        geometry, f"{{{DRAKE_NS}}}capsule", radius=f"{radius:g}", length=f"{np.linalg.norm(d):.6g}"
    )
    return collision


def _replace_mesh_collisions(robot: ET.Element, options: ConversionOptions) -> list[str]:
    """Drops mesh collisions; arm links get capsules to their child joints, the hand a box."""
    offsets = _child_joint_offsets(robot)
    ee_joint = next(
        j for j in robot.findall("joint") if j.find("child").get("link").endswith("end_effector")
    )
    hand = ee_joint.find("parent").get("link")
    ee_xyz = _floats(ee_joint.find("origin").get("xyz"))
    fixes = []
    for link in robot.findall("link"):
        name = link.get("name")
        dropped = [c for c in link.findall("collision") if c.find("geometry/mesh") is not None]
        for c in dropped:
            link.remove(c)
        if not dropped:
            continue
        if "finger" in name:
            fixes.append(f"link {name}: mesh collision dropped (gripper box covers the fingers)")
            continue
        radius = (
            options.wrist_capsule_radius
            if name.endswith(("_4", "_5", "_6"))
            else options.arm_capsule_radius
        )
        ends = [o for o in offsets.get(name, []) if np.linalg.norm(o) > 1e-3]
        if name == hand:
            ends = [ee_xyz * 0.55]  # the hand body, up to where the fingers start
        for end in ends:
            link.append(_capsule_between(np.zeros(3), end, radius))
        if name == hand:
            box = ET.SubElement(link, "collision", name="gripper_pad")
            ET.SubElement(
                box, "origin", xyz=" ".join(f"{x:.6g}" for x in ee_xyz * 0.85), rpy="0 0 0"
            )
            ET.SubElement(
                ET.SubElement(box, "geometry"),
                "box",
                size=" ".join(map(str, options.gripper_box_size)),
            )
        fixes.append(
            f"link {name}: mesh collision -> {len(ends)} capsule(s)"
            + (" + gripper_pad box" if name == hand else "")
        )
    return fixes


def _fix_transmissions(robot: ET.Element) -> list[str]:
    """One SimpleTransmission (reduction 1) per movable joint, in the URDF's joint order.

    So the plant's actuation vector follows the kinematic order (legs LF, RF, LH, RH, then
    the arm), the same order as the joints in q and v.
    """
    joints = {j.get("name"): j for j in robot.findall("joint")}
    movable = [
        n for n, j in joints.items() if j.get("type") in ("revolute", "continuous", "prismatic")
    ]
    fixes, existing = [], {}
    for t in list(robot.findall("transmission")):
        joint = t.find("joint").get("name")
        robot.remove(t)
        if joint not in movable:
            fixes.append(f"transmission of fixed joint {joint} removed")
        else:
            existing[joint] = t
    for name in movable:
        t = existing.get(name)
        if t is None:
            t = ET.Element("transmission", name=f"{name}_trans")
            ET.SubElement(t, "type").text = "transmission_interface/SimpleTransmission"
            ET.SubElement(
                ET.SubElement(t, "joint", name=name), "hardwareInterface"
            ).text = "EffortJointInterface"
            ET.SubElement(
                ET.SubElement(t, "actuator", name=f"{name}_actuator"), "mechanicalReduction"
            ).text = "1"
            fixes.append(
                f"joint {name}: SimpleTransmission added (effort limit {joints[name].find('limit').get('effort')})"
            )
        for reduction in t.iter("mechanicalReduction"):
            if reduction.text.strip() != "1":
                fixes.append(
                    f"joint {name}: mechanicalReduction {reduction.text.strip()} -> 1 (Drake ignores it; "
                    "the URDF effort limit is already joint-side)"
                )
                reduction.text = "1"
        robot.append(t)
    return fixes


def _close_fingers(robot: ET.Element, options: ConversionOptions) -> list[str]:
    """Rotates each fixed proximal finger joint's origin about its axis by a closing angle."""
    from pydrake.common.eigen_geometry import AngleAxis
    from pydrake.math import RollPitchYaw, RotationMatrix

    fixes = []
    for joint in robot.findall("joint"):
        name = joint.get("name")
        if joint.get("type") != "fixed" or "finger" not in name or "tip" in name:
            continue
        limit, axis, origin = joint.find("limit"), joint.find("axis"), joint.find("origin")
        angle = options.finger_close_fraction * float(limit.get("upper"))
        R0 = RotationMatrix(RollPitchYaw(_floats(origin.get("rpy"))))
        R = R0 @ RotationMatrix(
            AngleAxis(angle, _floats(axis.get("xyz")) / np.linalg.norm(_floats(axis.get("xyz"))))
        )
        origin.set("rpy", " ".join(f"{x:.9g}" for x in RollPitchYaw(R).vector()))
        fixes.append(f"joint {name}: welded closed at {angle:.3f} rad about its axis")
    return fixes
