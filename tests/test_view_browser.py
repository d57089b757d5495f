"""`gmpp view DATASET.h5 --web` end to end: the command serves the web viewer on 127.0.0.1, headless Chromium
opens it, and the screenshot shows the scene (colourful data pixels in the 3D view, not a blank canvas).

Needs Chromium (Debian: `apt-get install chromium`); skipped without it. Takes about a minute on 2 cores
(software WebGL).
"""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from grasp_fixtures import write_fixture

from gmpp_data.dataset import PreprocessConfig, preprocess
from gmpp_data.hands import load_hand
from gmpp_data.viz.browser import COLOURFUL, find_chromium, image_statistics, screenshot

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.skipif(find_chromium() is None, reason="chromium is not installed (Debian: apt-get install chromium; CI installs it)")
VIEW = "import typer; from cli.view import view; typer.run(view)"
SIZE = (1280, 800)


def _free_port_pair() -> int:
    for _ in range(50):
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            port = probe.getsockname()[1]
        try:
            with socket.socket() as a, socket.socket() as b:
                a.bind(("127.0.0.1", port))
                b.bind(("127.0.0.1", port + 1))
            return port
        except OSError:
            continue
    raise RuntimeError("no free port pair")


def test_web_viewer_shows_the_dataset_view(tmp_path):
    folder = tmp_path / "multidex"
    write_fixture(folder, load_hand("proc_tri3"), ["primitive+can"], 3, seed=5)
    dataset = tmp_path / "small.h5"
    preprocess(folder, dataset, config=PreprocessConfig(object_points=512, gripper_points=300, chunk=4))
    port = _free_port_pair()
    command = [sys.executable, "-c", VIEW, str(dataset), "--web", "--port", str(port)]
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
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
        shot = screenshot(url, size=SIZE, timeout=150)
        (tmp_path / "web.png").write_bytes(shot.png)
        _, _, pixels = image_statistics(shot.png)
        assert pixels.shape[:2] == (SIZE[1], SIZE[0])
        # the grasp view (left, below the top bar): the hand and the object cover its background, keypoints,
        # labels and the contact map add colour; a canvas without the scene is one colour plus thin grid lines
        view = pixels[60:-160, 20:int(0.55 * SIZE[0])].reshape(-1, 3)
        colours, counts = np.unique(view, axis=0, return_counts=True)
        covered = (np.abs(view - colours[counts.argmax()]).sum(axis=1) > 40).mean()
        colourful = ((view.max(axis=1) - view.min(axis=1)) > COLOURFUL).mean()
        where = f"({tmp_path / 'web.png'}: covered {covered:.3f}, colourful {colourful:.4f}, std {view.std():.1f})"
        assert shot.settled, f"the page kept changing for {shot.seconds:.0f} s {where}"
        assert covered > 0.10 and view.std() > 20 and colourful > 0.002, f"the 3D view does not show the scene {where}"
    finally:
        process.send_signal(signal.SIGINT)  # Ctrl-C: the command stops its server and exits normally
        rest, _ = process.communicate(timeout=30)
    assert process.returncode == 0, rest
    assert "stopped" in rest
