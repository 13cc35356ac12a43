"""Meshcat replays: camera framing and the self-contained StaticHtml file."""

from __future__ import annotations

from pathlib import Path

import numpy as np

# Camera placement for the robot at the origin: front-left, above, looking at the torso.
CAMERA_POSITION = np.array([1.25, -1.45, 0.95])
CAMERA_TARGET = np.array([0.15, 0.0, 0.4])


def frame_robot(meshcat, target=CAMERA_TARGET, position=CAMERA_POSITION) -> None:
    """Points Meshcat's default camera at the robot (kept in StaticHtml replays)."""
    meshcat.SetCameraPose(np.asarray(position, float), np.asarray(target, float))
    meshcat.SetProperty("/Axes", "visible", False)
    meshcat.SetProperty("/Grid", "visible", False)


def write_replay(meshcat, path: Path) -> Path:
    """Writes the current Meshcat scene and its recorded animation as one HTML file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(meshcat.StaticHtml())
    return path
