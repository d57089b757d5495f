"""Screenshots of the rerun web viewer in headless Chromium, for the docs and the browser test.

    python -m gmpp_data.viz.browser view.rrd docs/images/viewer-dataset.png [--size 1600x1000]

serves the recording on 127.0.0.1 (`output.serve_web`), opens it in headless Chromium driven over the DevTools
protocol (a minimal WebSocket client below; no extra dependency), waits until the canvas shows the scene and
stops changing, and writes a PNG. Chromium runs with the flags this offline machine needs (no first-run, sync,
component updates, QUIC or background networking; every host name except 127.0.0.1 unresolvable, so the web
viewer's update checks and usage reports fail at once instead of hanging) and software WebGL (SwiftShader).
Debian's package is ``chromium``; set GMPP_CHROMIUM to use another binary.
"""

from __future__ import annotations

import argparse
import base64
import io
import json
import os
import shutil
import socket
import struct
import subprocess
import tempfile
import time
import urllib.request
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gmpp_data.errors import GmppError
from gmpp_data.viz.output import free_port_pair, serve_web, stop_process

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
)
COLOURFUL = 60  # a pixel whose channels spread by more than this is "colourful": data, not the grey viewer UI


@dataclass(frozen=True)
class Screenshot:
    """png: the image bytes; colourful: fraction of colourful pixels; std: pixel standard deviation (whole
    page); seconds: time from navigation to this capture; ready: the page showed the data (the `ready` test) in
    this capture; settled: ready and unchanged (in the compared region) since the capture before; False when the
    timeout came first."""

    png: bytes
    colourful: float
    std: float
    seconds: float
    settled: bool
    ready: bool = True


def find_chromium() -> str | None:
    """$GMPP_CHROMIUM, else the first Chromium / Chrome on PATH, else None."""
    if os.environ.get("GMPP_CHROMIUM"):
        return os.environ["GMPP_CHROMIUM"]
    for name in CHROMIUM_NAMES:
        found = shutil.which(name)
        if found:
            return found
    return None


def image_statistics(png: bytes) -> tuple[float, float, np.ndarray]:
    """(colourful fraction, pixel std, RGB array) of a PNG."""
    from PIL import Image

    pixels = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.int16)
    return colourful_fraction(pixels), float(pixels.std()), pixels


def colourful_fraction(pixels: np.ndarray) -> float:
    """Fraction of the RGB pixels (any shape, last axis the channels) whose channels spread by > COLOURFUL."""
    pixels = np.asarray(pixels, np.int16)
    return float(((pixels.max(axis=-1) - pixels.min(axis=-1)) > COLOURFUL).mean())


class DevTools:
    """A minimal client of the Chrome DevTools protocol over one WebSocket (RFC 6455, text frames, client
    masking); `call` sends a command and returns its result, skipping the events in between."""

    def __init__(self, url: str, timeout: float = 30.0):
        host_port, path = url.split("://", 1)[1].split("/", 1)
        host, port = host_port.rsplit(":", 1)
        self.socket = socket.create_connection((host, int(port)), timeout=timeout)
        key = base64.b64encode(os.urandom(16)).decode()
        self.socket.sendall(
            (
                f"GET /{path} HTTP/1.1\r\nHost: {host_port}\r\nUpgrade: websocket\r\n"
                f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n"
            ).encode()
        )
        response = b""
        while b"\r\n\r\n" not in response:
            response += self._read(1)
        if b" 101 " not in response.split(b"\r\n", 1)[0]:
            raise GmppError(f"DevTools refused the WebSocket: {response.splitlines()[0]!r}")
        self.last_id = 0

    def _read(self, count: int) -> bytes:
        data = b""
        while len(data) < count:
            chunk = self.socket.recv(count - len(data))
            if not chunk:
                raise GmppError("the browser closed the DevTools connection")
            data += chunk
        return data

    def _send(self, opcode: int, payload: bytes) -> None:
        length = len(payload)
        if length < 126:
            header = struct.pack("!BB", 0x80 | opcode, 0x80 | length)
        elif length < 1 << 16:
            header = struct.pack("!BBH", 0x80 | opcode, 0x80 | 126, length)
        else:
            header = struct.pack("!BBQ", 0x80 | opcode, 0x80 | 127, length)
        mask = os.urandom(4)
        masked = (np.frombuffer(payload, np.uint8) ^ np.resize(np.frombuffer(mask, np.uint8), length)).tobytes()
        self.socket.sendall(header + mask + masked)

    def _message(self) -> dict:
        parts = []
        while True:
            first, second = self._read(2)
            length = second & 0x7F
            if length == 126:
                length = struct.unpack("!H", self._read(2))[0]
            elif length == 127:
                length = struct.unpack("!Q", self._read(8))[0]
            payload = self._read(length)
            opcode = first & 0x0F
            if opcode == 0x9:  # ping
                self._send(0xA, payload)
                continue
            if opcode == 0x8:
                raise GmppError("the browser closed the DevTools connection")
            parts.append(payload)
            if first & 0x80:
                return json.loads(b"".join(parts))

    def call(self, method: str, **params) -> dict:
        self.last_id += 1
        self._send(0x1, json.dumps({"id": self.last_id, "method": method, "params": params}).encode())
        while True:
            message = self._message()
            if message.get("id") == self.last_id:
                if "error" in message:
                    raise GmppError(f"DevTools {method}: {message['error'].get('message')}")
                return message["result"]

    def close(self) -> None:
        self.socket.close()


def _devtools_page(process: subprocess.Popen, profile: Path, timeout: float) -> str:
    """The WebSocket address of the browser's first page, read from DevToolsActivePort."""
    port_file = profile / "DevToolsActivePort"
    deadline = time.monotonic() + timeout
    while not (port_file.is_file() and len(port_file.read_text().splitlines()) >= 2):
        if process.poll() is not None:
            raise GmppError(f"chromium exited with code {process.returncode} before opening DevTools")
        if time.monotonic() > deadline:
            raise GmppError("chromium did not open its DevTools port")
        time.sleep(0.1)
    port = int(port_file.read_text().splitlines()[0])
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as response:
        targets = json.load(response)
    return next(t["webSocketDebuggerUrl"] for t in targets if t.get("type") == "page")


def screenshot(
    url: str,
    size: tuple[int, int] = (1600, 1000),
    timeout: float = 120.0,
    min_colourful: float = 0.01,
    interval: float = 2.0,
    chromium: str | None = None,
    ready: Callable[[np.ndarray], bool] | None = None,
    region: tuple[slice, slice] | None = None,
) -> Screenshot:
    """Open `url` in headless Chromium and capture it every `interval` s until the page shows the data and
    stops changing: `ready(pixels)` is true (default: >= `min_colourful` of the pixels are colourful) and two
    captures in a row are identical in `region` (rows, columns of the RGB array; default the whole page). After
    `timeout` s it returns the last capture, settled False.

    A test that knows where the data appears passes that part of the page as `region` and a `ready` that checks
    it: what the rest of the viewer does (a notification, the time panel) then neither delays nor fakes it."""
    chromium = chromium or find_chromium()
    if chromium is None:
        raise GmppError("chromium not found (Debian: apt-get install chromium; or set GMPP_CHROMIUM)")
    if ready is None:

        def ready(pixels: np.ndarray) -> bool:
            return colourful_fraction(pixels) >= min_colourful

    region = region or (slice(None), slice(None))
    # Chromium's helper processes may still write to the profile while they exit: ignore what they leave behind
    with tempfile.TemporaryDirectory(prefix="gmpp-chromium-", ignore_cleanup_errors=True) as folder:
        profile = Path(folder)
        command = [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "--remote-debugging-port=0", f"--window-size={size[0]},{size[1]}", "about:blank"]
        process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        devtools = None
        try:
            devtools = DevTools(_devtools_page(process, profile, timeout=30.0))
            devtools.call("Emulation.setDeviceMetricsOverride", width=size[0], height=size[1], deviceScaleFactor=1, mobile=False)
            start = time.monotonic()
            devtools.call("Page.navigate", url=url)
            previous = None
            while True:
                time.sleep(interval)
                png = base64.b64decode(devtools.call("Page.captureScreenshot", format="png")["data"])
                colourful, std, pixels = image_statistics(png)
                elapsed = time.monotonic() - start
                shown = bool(ready(pixels))
                compared = pixels[region]
                settled = shown and previous is not None and np.array_equal(compared, previous)
                if settled or elapsed > timeout:
                    return Screenshot(png, colourful, std, elapsed, settled, shown)
                previous = compared
        finally:
            if devtools is not None:
                devtools.close()
            stop_process(process, group=True)


def rrd_screenshot(
    rrd: Path, out: Path, size: tuple[int, int] = (1600, 1000), port: int | None = None, timeout: float = 120.0, min_colourful: float = 0.01
) -> Screenshot:
    """Serve `rrd` on 127.0.0.1:`port` (and `port` + 1; default: two free ones), capture the web viewer showing
    it, write `out` (PNG)."""
    with serve_web(Path(rrd), free_port_pair() if port is None else port) as server:
        shot = screenshot(server.url, size=size, timeout=timeout, min_colourful=min_colourful)
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    Path(out).write_bytes(shot.png)
    return shot


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="Screenshot of an .rrd recording in the rerun web viewer (headless Chromium).")
    parser.add_argument("rrd", type=Path)
    parser.add_argument("out", type=Path, help="PNG file to write")
    parser.add_argument("--size", default="1600x1000", help="viewport WIDTHxHEIGHT in pixels")
    parser.add_argument("--port", type=int, default=None, help="web viewer port on 127.0.0.1 (data on port + 1; default: two free ones)")
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds to wait for the page to settle")
    parser.add_argument(
        "--min-colourful", type=float, default=0.01, help="fraction of colourful pixels that shows the data has arrived (pastel scenes: lower it)"
    )
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.lower().split("x"))
    try:
        shot = rrd_screenshot(args.rrd, args.out, (width, height), args.port, args.timeout, args.min_colourful)
    except GmppError as error:
        raise SystemExit(f"error: {error}") from None
    state = (
        "settled"
        if shot.settled
        else (
            "timed out while the page kept changing, last capture"
            if shot.ready
            else "timed out before the page showed the data (--min-colourful?), last capture"
        )
    )
    print(f"wrote {args.out}: {state} after {shot.seconds:.0f} s, {100 * shot.colourful:.1f} % colourful pixels, std {shot.std:.1f}")


if __name__ == "__main__":
    main()
