"""Meshcat replays: camera framing and the self-contained StaticHtml file."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def frame_robot(meshcat, target, position) -> None:
    """Points Meshcat's default camera (scenario `outputs.camera_*`; kept in StaticHtml replays)."""
    meshcat.SetCameraPose(np.asarray(position, float), np.asarray(target, float))
    meshcat.SetProperty("/Axes", "visible", False)
    meshcat.SetProperty("/Grid", "visible", False)


def write_replay(meshcat, path: Path) -> Path:
    """Writes the current Meshcat scene and its recorded animation as one HTML file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(meshcat.StaticHtml())
    return path
