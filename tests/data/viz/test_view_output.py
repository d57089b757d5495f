"""Where `gmpp view` sends a recording: the flags' modes, rerun analytics off in the processes it starts, the
web server bound to 127.0.0.1 only, streaming to a viewer that listens, atomic .rrd files."""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
import rerun.blueprint as rrb

from gmpp_data.errors import GmppError
from gmpp_data.viz import (
    Output,
    Scene,
    choose_output,
    save_recording,
    serve_web,
    show,
    viewer_environment,
)
from gmpp_data.viz import output as out
from gmpp_data.viz.contents import read_recording
from gmpp_data.viz.output import free_port_pair

POINTS = np.random.default_rng(0).normal(size=(50, 3))


def _scene(log=None) -> Scene:
    def default_log(rec):
        rec.log("scene/points", rr.Points3D(POINTS), static=True)
        rec.set_time("grasp", sequence=3)
        rec.log("scene/moving", rr.Points3D(POINTS[:5]))

    return Scene(
        "gmpp_test_view", "test scene", rrb.Blueprint(rrb.Spatial3DView(origin="scene")), log or default_log, "test scene", default_save=Path("test.rrd")
    )


def _listening(port: int) -> set[str]:
    """Local addresses (hex, as /proc/net/tcp{,6} write them) listening on `port`."""
    addresses = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            address, hex_port = fields[1].split(":")
            if fields[3] == "0A" and int(hex_port, 16) == port:  # 0A = LISTEN
                addresses.add(address)
    return addresses


def test_choose_output(monkeypatch):
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.delenv("DISPLAY", raising=False)
    assert choose_output(default_save=Path("d.rrd")) == Output("save", Path("d.rrd"), fallback=True)
    assert choose_output(save=Path("x.rrd")) == Output("save", Path("x.rrd"))
    assert choose_output(web=True) == Output("web", None, out.WEB_PORT)
    assert choose_output(web=True, save=Path("x.rrd"), port=9300) == Output("web", Path("x.rrd"), 9300)
    monkeypatch.setenv("DISPLAY", ":0")
    assert choose_output() == Output("spawn", None, out.NATIVE_PORT)
    assert choose_output(headless=True, default_save=Path("d.rrd")) == Output("save", Path("d.rrd"))
    with pytest.raises(GmppError, match="must end in .rrd"):
        choose_output(save=Path("x.png"))
    with pytest.raises(GmppError, match="not a usable port"):
        choose_output(web=True, port=70000)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the private analytics configuration is Linux's")
def test_rerun_processes_run_with_analytics_disabled():
    env = viewer_environment()
    shown = subprocess.run([out.rerun_executable(), "analytics", "config"], env=env, capture_output=True, text=True, timeout=60, check=False)
    assert shown.returncode == 0, shown.stderr
    config = json.loads(shown.stdout)
    assert config["analytics_enabled"] is False
    assert Path(config["config_file_path"]).parent.parent == Path(env["XDG_CONFIG_HOME"])
    assert "Welcome to Rerun" not in shown.stderr  # no first-run banner either


def test_save_is_atomic(tmp_path):
    def failing(rec):
        rec.log("scene/points", rr.Points3D(POINTS))
        raise GmppError("stopped halfway")

    with pytest.raises(GmppError):
        save_recording(_scene(failing), tmp_path / "half.rrd")
    assert list(tmp_path.iterdir()) == []
    contents = read_recording(save_recording(_scene(), tmp_path / "whole.rrd"))
    assert contents.blueprints == 1 and {"/scene/points", "/scene/moving"} <= set(contents.entities)
    assert contents["/__properties"].static["RecordingInfo:name"] == ["test scene"]


def test_web_server_listens_on_localhost_only(tmp_path):
    path = save_recording(_scene(), tmp_path / "web.rrd")
    port = free_port_pair()
    with serve_web(path, port) as server:
        assert server.url.startswith(f"http://127.0.0.1:{port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{port + 1}%2Fproxy")
        assert _listening(port) == {"0100007F"} and _listening(port + 1) == {"0100007F"}  # 127.0.0.1, no 0.0.0.0 or ::
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10) as response:
            assert response.status == 200 and b"re_viewer" in response.read()
        with pytest.raises(GmppError, match="already in use"), serve_web(path, port):
            pass
    deadline = time.monotonic() + 10
    while _listening(port) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _listening(port)


def test_spawn_streams_to_a_listening_viewer(tmp_path):
    """A `rerun --save` receiver stands in for the native viewer (no display here): show() connects to it."""
    port = free_port_pair()
    received = tmp_path / "received.rrd"
    receiver = subprocess.Popen(
        [out.rerun_executable(), "--save", str(received), "--port", str(port), "--bind", "127.0.0.1"],
        env=viewer_environment(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 30
        while not _listening(port):
            assert time.monotonic() < deadline and receiver.poll() is None, "the receiver did not start"
            time.sleep(0.1)
        messages = []
        show(_scene(), Output("spawn", port=port), echo=messages.append)
        assert "sent to the rerun viewer" in messages[-1]
        deadline = time.monotonic() + 20
        while True:  # the receiver writes what it got as it arrives
            with contextlib.suppress(Exception):  # a file still being written may not parse yet
                contents = read_recording(received)
                if {"/scene/points", "/scene/moving"} <= set(contents.entities) and contents.blueprints:
                    break
            assert time.monotonic() < deadline, "the recording did not arrive"
            time.sleep(0.2)
        assert [row["grasp"] for row in contents["/scene/moving"].rows] == [3]
    finally:
        receiver.terminate()
        receiver.wait(10)


def test_a_viewer_that_cannot_start_is_a_one_line_error(monkeypatch):
    monkeypatch.setattr(out, "native_viewer_command", lambda port: [sys.executable, "-c", "raise SystemExit(3)"])
    port = free_port_pair()
    with pytest.raises(GmppError, match="exited with code 3 before listening"):
        show(_scene(), Output("spawn", port=port), echo=lambda text: None)
