"""Visual mesh conversion: upstream COLLADA (.dae) -> decimated, self-contained glTF.

Drake reads `.obj` and glTF but not `.dae`. Each upstream mesh becomes one `.gltf` file with
its buffers and textures embedded (binary buffers are ~3x smaller than OBJ text, which keeps
Meshcat replays small, and materials of different meshes never collide). Sub-meshes keep their own colours; textured sub-meshes keep their UVs
through decimation (quadric edge collapse by `fast_simplification`, UVs carried by the
collapse map of `replay_simplification`).
"""

from __future__ import annotations

import re
import tempfile
from pathlib import Path

import numpy as np
import trimesh

# The anymal_foot.dae of example-robot-data binds materials that its geometry does not use
# (a malformed <bind_material>); pycollada then drops the whole node. Stripping the block
# makes the geometry load with its default material.
_BIND_MATERIAL = re.compile(r"<bind_material>.*?</bind_material>", re.DOTALL)


def load_dae(path: Path) -> list[trimesh.Trimesh]:
    """Loads every sub-mesh of a COLLADA file, in the file's own frame (scene graph baked)."""
    scene = trimesh.load(str(path), force="scene")
    meshes = list(scene.dump()) if scene.geometry else []
    if not meshes:
        text = Path(path).read_text()
        stripped = _BIND_MATERIAL.sub("", text)
        if stripped == text:
            raise ValueError(f"{path}: no geometry could be read")
        with tempfile.TemporaryDirectory() as tmp:
            fixed = Path(tmp) / Path(path).name
            fixed.write_text(stripped)
            for image in Path(path).parent.glob("*.jpg"):
                (Path(tmp) / image.name).symlink_to(image)
            scene = trimesh.load(str(fixed), force="scene")
            meshes = list(scene.dump())
    if not meshes:
        raise ValueError(f"{path}: no geometry could be read")
    return meshes


def _has_texture(mesh: trimesh.Trimesh) -> bool:
    visual = mesh.visual
    material = getattr(visual, "material", None)
    image = getattr(material, "baseColorTexture", None) if material is not None else None
    uv = getattr(visual, "uv", None)
    return image is not None and uv is not None and len(uv) == len(mesh.vertices)


def _colour(mesh: trimesh.Trimesh) -> np.ndarray:
    """The sub-mesh's RGBA colour (uint8)."""
    material = getattr(mesh.visual, "material", None)
    factor = getattr(material, "baseColorFactor", None) if material is not None else None
    if factor is not None:
        return np.asarray(factor, dtype=np.uint8)
    return np.asarray(mesh.visual.main_color, dtype=np.uint8)


def _decimate(mesh: trimesh.Trimesh, target_faces: int) -> trimesh.Trimesh:
    """Quadric decimation to about `target_faces`, keeping colour and (mapped) UVs."""
    import fast_simplification

    if len(mesh.faces) <= target_faces or target_faces < 4:
        return mesh
    points = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    faces = np.ascontiguousarray(mesh.faces, dtype=np.int32)
    if not _has_texture(mesh):
        new_points, new_faces = fast_simplification.simplify(
            points, faces, target_count=target_faces
        )
        out = trimesh.Trimesh(vertices=new_points, faces=new_faces, process=False)
        out.visual = trimesh.visual.ColorVisuals(out, face_colors=_colour(mesh))
        return out
    _, _, collapses = fast_simplification.simplify(
        points, faces, target_count=target_faces, return_collapses=True
    )
    new_points, new_faces, mapping = fast_simplification.replay_simplification(
        points.astype(np.float32), faces, collapses
    )
    out = trimesh.Trimesh(vertices=np.asarray(new_points, float), faces=new_faces, process=False)
    uv = np.zeros((len(new_points), 2))
    valid = mapping >= 0
    uv[mapping[valid]] = mesh.visual.uv[valid]
    out.visual = trimesh.visual.TextureVisuals(uv=uv, material=mesh.visual.material.copy())
    return out


def _merge_by_colour(meshes: list[trimesh.Trimesh]) -> list[trimesh.Trimesh]:
    """Concatenates untextured sub-meshes of the same colour: fewer materials and draw calls."""
    textured = [m for m in meshes if _has_texture(m)]
    by_colour: dict[tuple, list[trimesh.Trimesh]] = {}
    for m in meshes:
        if not _has_texture(m):
            by_colour.setdefault(tuple(_colour(m)), []).append(m)
    merged = []
    for colour, group in by_colour.items():
        plain = [trimesh.Trimesh(vertices=g.vertices, faces=g.faces, process=False) for g in group]
        combined = trimesh.util.concatenate(plain)
        # COLLADA exports are often triangle soups; decimation needs shared vertices.
        combined.merge_vertices()
        combined.visual = trimesh.visual.ColorVisuals(
            combined, face_colors=np.asarray(colour, np.uint8)
        )
        merged.append(combined)
    for m in textured:
        m.merge_vertices(merge_tex=False, merge_norm=True)
    return merged + textured


def convert_dae_to_gltf(dae: Path, out_file: Path, face_budget: int, texture_px: int = 512) -> Path:
    """Converts one COLLADA mesh to a self-contained glTF (`out_file`), ~`face_budget` faces.

    The budget is split over sub-meshes in proportion to their face counts; textures are
    embedded, downscaled to at most `texture_px` pixels a side.
    """
    meshes = _merge_by_colour(load_dae(Path(dae)))
    total = sum(len(m.faces) for m in meshes)
    scale = min(1.0, face_budget / max(total, 1))
    scene = trimesh.Scene()
    for i, mesh in enumerate(meshes):
        part = _decimate(mesh, max(8, int(len(mesh.faces) * scale)))
        if _has_texture(part):
            _downscale_texture(part.visual.material, texture_px)
            part.visual.material.doubleSided = True
        else:
            part.visual = trimesh.visual.TextureVisuals(
                material=trimesh.visual.material.PBRMaterial(
                    name=f"colour_{i}",
                    baseColorFactor=_colour_of_faces(part),
                    metallicFactor=0.1,
                    roughnessFactor=0.7,
                    doubleSided=True,
                )
            )
        scene.add_geometry(part, geom_name=f"part_{i}")
    # glTF is y-up and Drake turns it z-up on load; our data is z-up, so pre-rotate it.
    scene.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))
    files = trimesh.exchange.gltf.export_gltf(scene, embed_buffers=True, include_normals=False)
    out_file.parent.mkdir(parents=True, exist_ok=True)
    out_file.write_bytes(files["model.gltf"])
    return out_file


def _downscale_texture(material, max_px: int) -> None:
    image = getattr(material, "baseColorTexture", None)
    if image is not None and max(image.size) > max_px:
        ratio = max_px / max(image.size)
        material.baseColorTexture = image.resize(
            (max(1, int(image.size[0] * ratio)), max(1, int(image.size[1] * ratio)))
        )


def _colour_of_faces(mesh: trimesh.Trimesh) -> np.ndarray:
    colours = getattr(mesh.visual, "face_colors", None)
    if colours is None or len(colours) == 0:
        return np.array([180, 180, 180, 255], np.uint8)
    return np.asarray(colours[0], np.uint8)
