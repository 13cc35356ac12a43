"""The `stand` replay is a self-contained page that headless Chromium renders with the robot."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from alma.viz.replay import write_replay

pytestmark = pytest.mark.browser
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def screenshot(html, png, tmp_path):
    subprocess.run(
        [
            CHROMIUM,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
            f"--user-data-dir={tmp_path / ('chrome-' + png.stem)}",
            "--window-size=640,480",
            "--virtual-time-budget=4000",
            f"--screenshot={png}",
            f"file://{html}",
        ],
        check=True,
        capture_output=True,
        timeout=240,
    )
    import matplotlib.image

    return matplotlib.image.imread(str(png))[..., :3]


def test_replay_is_small_and_self_contained(stand_run):
    html = stand_run.out_dir / "replay.html"
    text = html.read_text()
    assert html.stat().st_size < 15e6
    assert "http://" not in text.replace("http://www.w3.org", "")  # no external resources


@pytest.mark.skipif(
    CHROMIUM is None, reason="Debian chromium not installed (make .venv installs it)"
)
def test_replay_screenshot_shows_the_robot(stand_run, tmp_path):
    with_robot = screenshot(stand_run.out_dir / "replay.html", tmp_path / "with.png", tmp_path)
    # The same scene without the robot: the recorded page with the robot's subtree deleted.
    meshcat = stand_run.meshcat
    assert meshcat.HasPath("/drake/visualizer/anymal_kinova")
    meshcat.Delete("/drake/visualizer/anymal_kinova")
    empty_html = write_replay(meshcat, tmp_path / "empty.html")
    without = screenshot(empty_html, tmp_path / "without.png", tmp_path)
    assert with_robot.shape == without.shape
    changed = np.abs(with_robot - without).max(axis=2) > 0.1
    # The robot covers a real part of the view, centred where the camera looks.
    assert changed.mean() > 0.03, changed.mean()
    rows, cols = np.nonzero(changed)
    h, w = changed.shape
    assert 0.2 * w < cols.mean() < 0.8 * w and 0.15 * h < rows.mean() < 0.85 * h
    # And the page is not blank: the empty scene has the ground and sky.
    assert without.std() > 0.02
