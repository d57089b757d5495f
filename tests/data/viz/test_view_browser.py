"""`gmpp view DATASET.h5 --web` end to end: the command serves the web viewer on 127.0.0.1, headless Chromium
opens it, and the screenshot shows the scene (colourful data pixels in the 3D view, not a blank canvas).

Needs Chromium (Debian: `apt-get install chromium`); skipped without it. Takes about a minute on 2 cores
(software WebGL), up to 3 minutes when the scene never shows.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from grasp_fixtures import write_fixture

from gmpp_data.dataset import PreprocessConfig, preprocess
from gmpp_data.hands import load_hand
from gmpp_data.viz.browser import colourful_fraction, find_chromium, image_statistics, screenshot
from gmpp_data.viz.output import free_port_pair
from conftest import REPO_ROOT

requires_chromium = pytest.mark.skipif(find_chromium() is None, reason="chromium is not installed (Debian: apt-get install chromium; CI installs it)")
VIEW = "import typer; from cli.view import view; typer.run(view)"
SIZE = (1280, 800)
# the grasp view: the left 3D view below the top bar and above its bottom edge; the data appears there, and only
# there is the page compared for settling (a notification or the time panel elsewhere does not matter)
GRASP_VIEW = (slice(60, SIZE[1] - 160), slice(20, int(0.55 * SIZE[0])))


def _view_statistics(pixels: np.ndarray) -> tuple[float, float, float]:
    """(covered, colourful, std) of the grasp view: the fraction of pixels off its background colour, the
    fraction of colourful ones, and the pixel standard deviation."""
    view = pixels[GRASP_VIEW].reshape(-1, 3)
    colours, counts = np.unique(view, axis=0, return_counts=True)
    covered = float((np.abs(view - colours[counts.argmax()]).sum(axis=1) > 40).mean())
    return covered, colourful_fraction(view), float(view.std())


def _shows_scene(pixels: np.ndarray) -> bool:
    """The hand and the object cover the grasp view's background, keypoints, labels and the contact map add
    colour. A canvas without the scene is one colour plus thin grid lines; rerun's welcome page has covered
    0.04; the view with only the palm and the object loaded has colourful 0.002 (the full scene: covered 0.22,
    colourful 0.006, std 49)."""
    covered, colourful, std = _view_statistics(pixels)
    return covered > 0.15 and colourful > 0.004 and std > 20


def test_the_scene_check_rejects_a_blank_canvas():
    canvas = np.full((SIZE[1], SIZE[0], 3), 250, np.int16)
    canvas[::80] = canvas[:, ::80] = 200  # the grid
    assert not _shows_scene(canvas)
    canvas[300:500, 200:500] = 120  # a grey block (the object alone, no contact map or labels): not colourful
    assert not _shows_scene(canvas)


@pytest.mark.slow
@requires_chromium
def test_web_viewer_shows_the_dataset_view(tmp_path):
    folder = tmp_path / "multidex"
    write_fixture(folder, load_hand("proc_tri3"), ["primitive+can"], 3, seed=5)
    dataset = tmp_path / "small.h5"
    preprocess(folder, dataset, config=PreprocessConfig(object_points=512, gripper_points=300, chunk=4))
    port = free_port_pair()
    command = [sys.executable, "-c", VIEW, str(dataset), "--web", "--port", str(port)]
    process = subprocess.Popen(command, cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        url, output = None, []
        deadline = time.monotonic() + 120
        while url is None:
            line = process.stdout.readline()
            assert line or process.poll() is None, "".join(output)
            assert time.monotonic() < deadline, "no URL printed: " + "".join(output)
            output.append(line)
            if "serving the web viewer at " in line:
                url = line.split("serving the web viewer at ", 1)[1].strip()
        assert url.startswith(f"http://127.0.0.1:{port}/?url=")
        shot = screenshot(url, size=SIZE, timeout=120, ready=_shows_scene, region=GRASP_VIEW)
        (tmp_path / "web.png").write_bytes(shot.png)
        _, _, pixels = image_statistics(shot.png)
        assert pixels.shape[:2] == (SIZE[1], SIZE[0])
        covered, colourful, std = _view_statistics(pixels)
        where = f"({tmp_path / 'web.png'}: covered {covered:.3f}, colourful {colourful:.4f}, std {std:.1f})"
        assert _shows_scene(pixels), f"the 3D view does not show the scene after {shot.seconds:.0f} s {where}"
        assert shot.settled, f"the 3D view kept changing for {shot.seconds:.0f} s {where}"
    finally:
        process.send_signal(signal.SIGINT)  # Ctrl-C: the command stops its server and exits normally
        try:
            rest, _ = process.communicate(timeout=90)  # slow on a loaded 2-core machine
        except subprocess.TimeoutExpired:
            process.kill()
            rest, _ = process.communicate()
            pytest.fail(f"gmpp view --web did not stop within 90 s of Ctrl-C: {rest}")
    assert process.returncode == 0, rest
    assert "stopped" in rest
