"""Where a view goes: the native rerun viewer, the web viewer served on this machine only, or an .rrd file.

    scene = dataset_scene("data.h5")                       # read and checked; nothing is written yet
    show(scene, choose_output(save=None, web=False))        # native viewer, or data.rrd without a display

Modes (docs/viewer.md):
- ``spawn``: start the native viewer (``rerun`` from the rerun-sdk wheel) listening on 127.0.0.1:`port` (9876,
  rerun's default; a viewer already listening there is reused) and stream the recording to it.
- ``web``: write the recording to an .rrd (the ``--save`` file, else a temporary one), then serve it with
  ``rerun FILE --serve-web --bind 127.0.0.1``: the web viewer on 127.0.0.1:`port` (9090) and its data on
  127.0.0.1:`port + 1`, until Ctrl-C.
- ``save``: write the .rrd and stop. Without a display (no ``$DISPLAY`` / ``$WAYLAND_DISPLAY`` on Linux) and
  without ``--save`` or ``--web``, gmpp saves to ``<input stem>.rrd`` in the current folder and says how to open it.

Files are written atomically (a temporary file renamed when logging finished), so a failed view leaves none.

Analytics: every rerun process gmpp starts gets `viewer_environment()`, which turns rerun's usage analytics off
(see there); the SDK itself sends none when logging or saving.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import quote

import rerun as rr
import rerun.blueprint as rrb

from gmpp_data.errors import GmppError
from gmpp_data.paths import atomic_path, cache_dir

LOCALHOST = "127.0.0.1"
NATIVE_PORT = 9876  # rerun's default viewer port: an open viewer is reused
WEB_PORT = 9090  # the web viewer; its gRPC data server listens on WEB_PORT + 1
STARTUP_TIMEOUT = 30.0


@dataclass(frozen=True)
class Scene:
    """A view ready to be logged: everything was read and checked when it was built.

    application_id : rerun application (the viewer keeps one layout per application)
    name : recording name shown in the viewer, e.g. "proc_tri3 on primitive+can (small.h5)"
    blueprint : the layout, sent before any data
    log : logs every stream into a recording
    summary : one line for the terminal, e.g. "12 grasps of proc_tri3 on primitive+can"
    notes : what the user should know about the view (e.g. "no trajectory file: start poses only")
    default_save : the .rrd used when there is no display
    """

    application_id: str
    name: str
    blueprint: rrb.Blueprint
    log: Callable[[rr.RecordingStream], None]
    summary: str
    notes: tuple[str, ...] = ()
    default_save: Path = Path("view.rrd")


@dataclass(frozen=True)
class Output:
    """mode: "spawn" | "web" | "save"; save: the .rrd to write (web: optional); port: viewer port;
    fallback: True when "save" was chosen because there is no display."""

    mode: str
    save: Path | None = None
    port: int | None = None
    fallback: bool = False

    def __post_init__(self):
        if self.mode not in ("spawn", "web", "save"):
            raise ValueError(f"unknown output mode {self.mode!r}")
        if self.mode == "save" and self.save is None:
            raise ValueError("mode 'save' needs a path")


@dataclass
class WebServer:
    """A running `rerun --serve-web` child; `url` opens the recording in a browser."""

    url: str
    process: subprocess.Popen
    log_path: Path = field(repr=False)


def has_display() -> bool:
    """Whether a native window can open: on Linux an X11 or Wayland display; macOS and Windows always."""
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def choose_output(
    save: Path | None = None, web: bool = False, headless: bool = False, port: int | None = None, default_save: Path = Path("view.rrd")
) -> Output:
    """The output the `gmpp view` flags ask for (module docstring)."""
    if save is not None and Path(save).suffix != ".rrd":
        raise GmppError(f"{save}: --save writes a rerun recording, the file name must end in .rrd")
    if port is not None and not 1 <= port <= 65534:
        raise GmppError(f"--port {port}: not a usable port (1-65534)")
    if web:
        return Output("web", Path(save) if save else None, port or WEB_PORT)
    if save is not None:
        return Output("save", Path(save))
    if headless or not has_display():
        return Output("save", Path(default_save), fallback=not headless)
    return Output("spawn", None, port or NATIVE_PORT)


def rerun_executable() -> str:
    """The `rerun` binary shipped in the rerun-sdk wheel (rerun_cli), else one on PATH."""
    try:
        import rerun_cli

        shipped = Path(rerun_cli.__file__).parent / ("rerun.exe" if sys.platform.startswith("win") else "rerun")
        if shipped.is_file():
            return str(shipped)
    except ImportError:
        pass
    found = shutil.which("rerun")
    if found is None:
        raise GmppError("the rerun viewer executable was not found (install rerun-sdk, which ships it)")
    return found


def viewer_environment() -> dict[str, str]:
    """The environment for the rerun processes gmpp starts, with rerun's usage analytics off.

    rerun 0.41 has no variable to turn analytics off. Its native analytics read `analytics.json` in rerun's
    config folder, the file `rerun analytics disable` writes ({"analytics_enabled": false, ...}), and stay off
    while the variable CI is set. On Linux rerun finds that folder through XDG_CONFIG_HOME, so gmpp points it at
    its own folder holding a disabled configuration: the user's configuration is left alone and no first-run
    banner is printed. macOS and Windows place the folder elsewhere; there gmpp sets CI=1.
    The web viewer (in the browser) reports its own usage; it has no option to stop that (docs/viewer.md).
    """
    env = dict(os.environ)
    if sys.platform.startswith("linux"):
        config_home = cache_dir("rerun-config")
        config_file = config_home / "rerun" / "analytics.json"
        config = {
            "analytics_enabled": False,
            "analytics_id": "gmpp-analytics-disabled",
            "metadata": {},
            "config_file_path": str(config_file),
            "data_dir_path": str(config_home / "rerun-data"),
        }
        text = json.dumps(config, indent=2) + "\n"
        if not config_file.is_file() or config_file.read_text() != text:
            config_file.parent.mkdir(parents=True, exist_ok=True)
            config_file.write_text(text)
        env["XDG_CONFIG_HOME"] = str(config_home)
    else:
        env["CI"] = "1"
    env.pop("FORCE_RERUN_ANALYTICS", None)
    return env


def new_recording(scene: Scene) -> rr.RecordingStream:
    """A fresh recording of `scene` (its own id), without the automatic log_time / log_tick timelines."""
    rec = rr.RecordingStream(scene.application_id, recording_id=str(uuid.uuid4()))
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    return rec


def _log_scene(rec: rr.RecordingStream, scene: Scene) -> None:
    rec.send_blueprint(scene.blueprint, make_active=True, make_default=True)  # layout first, then the data
    rec.send_recording_name(scene.name)
    scene.log(rec)
    rec.flush()


def save_recording(scene: Scene, path: Path) -> Path:
    """Log `scene` into `path` (.rrd), atomically: nothing is left behind when logging fails."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = new_recording(scene)
    with atomic_path(path, suffix=".partial") as tmp:
        try:
            rec.save(str(tmp))
            _log_scene(rec, scene)
        finally:
            rec.disconnect()  # closes the file and writes its footer
    return path


def _port_is_open(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.settimeout(0.2)
        return probe.connect_ex((LOCALHOST, port)) == 0


def _check_port_free(port: int, what: str) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        try:
            probe.bind((LOCALHOST, port))
        except OSError:
            raise GmppError(f"port {port} ({what}) is already in use on {LOCALHOST}; choose another with --port") from None


def free_port_pair() -> int:
    """A port p with p and p + 1 both free on 127.0.0.1 (for a web viewer and its data), asked of the system."""
    for _ in range(50):
        with socket.socket() as probe:
            probe.bind((LOCALHOST, 0))
            port = probe.getsockname()[1]
        if port < 65000:
            try:
                with socket.socket() as a, socket.socket() as b:
                    a.bind((LOCALHOST, port))
                    b.bind((LOCALHOST, port + 1))
                return port
            except OSError:
                continue
    raise GmppError(f"found no two free neighbouring ports on {LOCALHOST}")


def stop_process(process: subprocess.Popen, grace: float = 10.0, group: bool = False) -> None:
    """Terminate a child (with `group`: its whole process group, e.g. Chromium and its helpers, started with
    start_new_session=True) and wait for it; kill it when it is still there after `grace` s."""

    def send(sig) -> None:
        try:
            os.killpg(process.pid, sig) if group else process.send_signal(sig)
        except ProcessLookupError:
            pass

    if process.poll() is not None and not group:
        return
    send(signal.SIGTERM)
    try:
        process.wait(grace)
    except subprocess.TimeoutExpired:
        send(signal.SIGKILL)
        process.wait()
    if group:
        send(signal.SIGKILL)  # helpers that outlived the main process


def check_web_ports(port: int) -> None:
    """The web viewer's port and its data port (`port` + 1) are free on 127.0.0.1, else a GmppError."""
    _check_port_free(port, "web viewer")
    _check_port_free(port + 1, "web viewer data")


def _wait_for_port(process: subprocess.Popen, port: int, log_path: Path | None, what: str) -> None:
    deadline = time.monotonic() + STARTUP_TIMEOUT
    while not _port_is_open(port):
        code = process.poll()
        if code is not None:
            tail = log_path.read_text(errors="replace").strip().splitlines()[-1:] if log_path else []
            raise GmppError(f"the {what} exited with code {code} before listening on port {port}" + (f": {tail[0][:200]}" if tail else ""))
        if time.monotonic() > deadline:
            process.terminate()
            raise GmppError(f"the {what} did not listen on port {port} within {STARTUP_TIMEOUT:.0f} s")
        time.sleep(0.1)


def web_url(web_port: int, grpc_port: int) -> str:
    """The address that opens the web viewer on `web_port` connected to the data server on `grpc_port`."""
    data = f"rerun+http://{LOCALHOST}:{grpc_port}/proxy"
    return f"http://{LOCALHOST}:{web_port}/?url={quote(data, safe='')}"


@contextlib.contextmanager
def serve_web(rrd: Path, port: int = WEB_PORT) -> Iterator[WebServer]:
    """Serve `rrd` to web browsers on this machine only: the viewer on 127.0.0.1:`port`, data on `port` + 1.

    The server runs while the context is open (`rerun FILE --serve-web --bind 127.0.0.1`, analytics off); its
    output goes to a log file shown on failure.
    """
    rrd = Path(rrd)
    if not rrd.is_file():
        raise GmppError(f"{rrd}: recording not found")
    grpc_port = port + 1
    check_web_ports(port)
    with tempfile.TemporaryDirectory(prefix="gmpp-web-") as folder:
        log_path = Path(folder) / "rerun.log"
        command = [rerun_executable(), str(rrd), "--serve-web", "--bind", LOCALHOST, "--web-viewer-port", str(port), "--port", str(grpc_port)]
        with open(log_path, "wb") as log:
            process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, env=viewer_environment())
        try:
            _wait_for_port(process, port, log_path, "rerun web server")
            _wait_for_port(process, grpc_port, log_path, "rerun web server")
            yield WebServer(web_url(port, grpc_port), process, log_path)
        finally:
            stop_process(process)


def native_viewer_command(port: int) -> list[str]:
    """The native viewer, listening for recordings on 127.0.0.1:`port` only."""
    return [rerun_executable(), "--port", str(port), "--bind", LOCALHOST, "--expect-data-soon"]


def spawn_viewer(port: int = NATIVE_PORT) -> str:
    """Make sure a native viewer listens on 127.0.0.1:`port` (reusing one that does); returns its gRPC address.
    The viewer outlives gmpp (its own session), like `rr.spawn`'s."""
    if not _port_is_open(port):
        process = subprocess.Popen(
            native_viewer_command(port),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=viewer_environment(),
            start_new_session=True,
        )
        _wait_for_port(process, port, None, "native rerun viewer (is there a display? else use --save or --web)")
    return f"rerun+http://{LOCALHOST}:{port}/proxy"


def stream_to_viewer(scene: Scene, address: str) -> None:
    """Log `scene` into the viewer listening at gRPC `address`."""
    rec = new_recording(scene)
    rec.connect_grpc(address)
    try:
        _log_scene(rec, scene)
    finally:
        rec.disconnect()


def show(scene: Scene, output: Output, echo: Callable[[str], None] = print) -> None:
    """Send `scene` where `output` says; `web` blocks until Ctrl-C. Messages for the user go to `echo`."""
    for note in scene.notes:
        echo(f"note: {note}")
    if output.mode == "spawn":
        stream_to_viewer(scene, spawn_viewer(output.port or NATIVE_PORT))
        echo(f"{scene.summary}: sent to the rerun viewer on {LOCALHOST}:{output.port or NATIVE_PORT}")
        return
    if output.mode == "save":
        path = save_recording(scene, output.save)
        echo(f"{scene.summary}: saved {path}")
        if output.fallback:
            echo(f"no display found: open it with `rerun {path}` where there is one, or run this command again with --web to serve it to a browser")
        return
    check_web_ports(output.port or WEB_PORT)  # before the recording is written: a port in use leaves no file
    with contextlib.ExitStack() as stack:
        if output.save is not None:
            path = save_recording(scene, output.save)
            echo(f"{scene.summary}: saved {path}")
        else:
            folder = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="gmpp-view-")))
            path = save_recording(scene, folder / "view.rrd")
        server = stack.enter_context(serve_web(path, output.port or WEB_PORT))
        echo(f"{scene.summary}: serving the web viewer at {server.url}")
        echo(
            f"(bound to {LOCALHOST} only: from another machine, forward ports {output.port or WEB_PORT} and "
            f"{(output.port or WEB_PORT) + 1} over ssh; Ctrl-C stops)"
        )
        # Ctrl-C must stop it even when started by a parent that ignores SIGINT (Python then installs no handler)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        try:
            code = server.process.wait()
        except KeyboardInterrupt:
            echo("stopped")
            return
        raise GmppError(f"the rerun web server stopped (exit code {code})")
