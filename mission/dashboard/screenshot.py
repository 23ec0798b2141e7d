"""Screenshots of the dashboard without a display: a recording served to Rerun's web viewer
(:mod:`.serve`, in a child process), opened in headless Chromium, driven over the
DevTools protocol (a websocket).

Driving the tabs: the viewer is connected to the server's gRPC relay, so a blueprint sent
there (``send_blueprint(make_active=True)``, same application) replaces the layout live.
One page load then serves every screenshot: the default layout, then the same layout with
each tab made active in turn. (The viewer is one egui canvas, so clicking a tab would need
its pixel position; no URL parameter selects a tab; a page load per tab would stream the
recording again each time.)

Loading: the viewer takes in data between frames, and under the software rasterizer a
frame of the full dashboard is expensive, so the recording streams in under a one-image
loading layout at a small page size; the server turns that image green after the last
chunk (the stream is in order); the first layout is drawn at that size too, and only then
is the page resized to the screenshot size.

Chromium under the software rasterizer: WebGPU fails there ("createBuffer ... too
large"), so the viewer runs with ``renderer=webgl`` on ANGLE's SwiftShader.
"""

from __future__ import annotations

import base64
import contextlib
import itertools
import json
import logging
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.parse
import urllib.request
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

#: Debian's package, and the names its browser may have on PATH.
CHROMIUM_PACKAGE = "chromium"
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
SIZE = (1600, 1000)
LOAD_SIZE = (480, 300)
APPLICATION_ID = "rollerwalk"


class ScreenshotError(RuntimeError):
    """The viewer or the browser did not start, or the page never settled."""


def find_chromium() -> str | None:
    """The headless-capable Chromium on PATH, or None."""
    for name in CHROMIUM_NAMES:
        exe = shutil.which(name)
        if exe:
            return exe
    return None


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def rerun_cli() -> list[str]:
    """The ``rerun`` CLI of this Python's rerun-sdk (next to the interpreter, else -m)."""
    exe = Path(sys.executable).with_name("rerun")
    return [str(exe)] if exe.is_file() else [sys.executable, "-m", "rerun"]


def stop_process_group(proc: subprocess.Popen, timeout_s: float = 5.0) -> None:
    """End a child started in its own session, and its children: SIGTERM, then SIGKILL."""
    if proc.poll() is not None:
        return
    for sig in (signal.SIGTERM, signal.SIGKILL):
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)
        try:
            proc.wait(timeout_s)
            return
        except subprocess.TimeoutExpired:
            continue


class RecordingServer:
    """A child process (:mod:`.serve`) serving a recording (``None``: none) to the web
    viewer on free loopback ports. Context manager; :meth:`close` is safe twice."""

    def __init__(self, rrd: str | Path | None, recording_id: str = "empty") -> None:
        self.rrd = rrd
        self.recording_id = recording_id
        self.web_port, self.grpc_port = free_port(), free_port()
        self.proc: subprocess.Popen | None = None

    @property
    def grpc_url(self) -> str:
        return f"rerun+http://127.0.0.1:{self.grpc_port}/relay"

    def url(self, renderer: str | None = None) -> str:
        """The page to open (``renderer``: e.g. ``webgl`` for software rasterizers)."""
        q = {"url": self.grpc_url}
        if renderer:
            q["renderer"] = renderer
        return f"http://127.0.0.1:{self.web_port}/?{urllib.parse.urlencode(q)}"

    def start(self, timeout_s: float = 120.0) -> RecordingServer:
        cmd = [sys.executable, "-m", "mission.dashboard.serve", "--web-port", str(self.web_port),
               "--grpc-port", str(self.grpc_port), "--recording-id", self.recording_id]
        if self.rrd is not None:
            cmd.insert(3, str(self.rrd))
        # the child runs this very package (a work tree may shadow the installed one)
        root = str(Path(__file__).resolve().parents[2])
        path = os.environ.get("PYTHONPATH")
        env = {**os.environ, "RERUN_ANALYTICS": "0",
               "PYTHONPATH": root if not path else f"{root}{os.pathsep}{path}"}
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                     stdin=subprocess.DEVNULL, start_new_session=True, env=env)
        line = _read_line(self.proc, timeout_s)
        if line.strip() != "serving":
            self.close()
            raise ScreenshotError(f"the recording server did not start: {line!r}")
        return self

    def close(self) -> None:
        if self.proc is not None:
            stop_process_group(self.proc)
            if self.proc.stdout:
                self.proc.stdout.close()
            self.proc = None

    def __enter__(self) -> RecordingServer:
        return self.start() if self.proc is None else self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _read_line(proc: subprocess.Popen, timeout_s: float) -> str:
    """A child's first stdout line, or "" if it exits or stays silent for ``timeout_s``."""
    out: list[str] = []
    th = threading.Thread(target=lambda: out.append(proc.stdout.readline().decode()), daemon=True)
    th.start()
    th.join(timeout_s)
    return out[0] if out else ""


class HeadlessChromium:
    """One headless Chromium page driven over the DevTools protocol (a websocket).
    Context manager; :meth:`close` is safe twice."""

    FLAGS = ("--headless=new", "--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader",
             "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist", "--hide-scrollbars",
             "--mute-audio", "--no-first-run", "--no-default-browser-check",
             "--disable-extensions", "--disable-dev-shm-usage",
             # a headless page counts as hidden: keep its frames and timers running
             "--disable-background-timer-throttling", "--disable-renderer-backgrounding",
             "--disable-backgrounding-occluded-windows")

    def __init__(self, exe: str | None = None, size: tuple[int, int] = LOAD_SIZE) -> None:
        self.exe = exe or find_chromium()
        if self.exe is None:
            raise ScreenshotError(f"no Chromium found (tried {', '.join(CHROMIUM_NAMES)}); "
                                  f"install the Debian package '{CHROMIUM_PACKAGE}'")
        self.size = size
        self.profile = tempfile.mkdtemp(prefix="rollerwalk-chromium-")
        self.proc: subprocess.Popen | None = None
        self.ws: Any = None
        self._ids = itertools.count(1)

    def start(self, timeout_s: float = 30.0) -> HeadlessChromium:
        from websockets.sync.client import connect

        w, h = self.size
        self.proc = subprocess.Popen(
            [self.exe, *self.FLAGS, f"--window-size={w},{h}", "--remote-debugging-port=0",
             f"--user-data-dir={self.profile}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL,
            start_new_session=True)
        port_file = Path(self.profile) / "DevToolsActivePort"
        deadline = time.monotonic() + timeout_s
        page = None
        while page is None:
            if self.proc.poll() is not None:
                raise ScreenshotError(f"{self.exe} exited ({self.proc.returncode}) at start")
            if time.monotonic() > deadline:
                self.close()
                raise ScreenshotError(f"{self.exe} opened no DevTools port in {timeout_s:.0f} s")
            try:
                port = int(port_file.read_text().split()[0])
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/json", timeout=2.0) as r:
                    page = next(t for t in json.load(r) if t.get("type") == "page")
            except (OSError, ValueError, IndexError, StopIteration):
                time.sleep(0.1)
        self.ws = connect(page["webSocketDebuggerUrl"], max_size=2 ** 28, proxy=None,
                          open_timeout=timeout_s)
        self.set_size(*self.size)
        return self

    def call(self, method: str, timeout_s: float = 120.0, **params: Any) -> dict[str, Any]:
        """One DevTools command; its result (events in between are skipped)."""
        i = next(self._ids)
        self.ws.send(json.dumps({"id": i, "method": method, "params": params}))
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise ScreenshotError(f"no answer to {method} within {timeout_s:.0f} s")
            m = json.loads(self.ws.recv(timeout=left))
            if m.get("id") == i:
                if "error" in m:
                    raise ScreenshotError(f"{method}: {m['error']}")
                return m.get("result", {})

    def set_size(self, w: int, h: int) -> None:
        self.size = (w, h)
        self.call("Emulation.setDeviceMetricsOverride", width=w, height=h, deviceScaleFactor=1,
                  mobile=False)

    def navigate(self, url: str, timeout_s: float = 60.0) -> None:
        """Open ``url`` and wait for its load event."""
        self.call("Page.enable")
        self.call("Page.navigate", url=url)
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            m = json.loads(self.ws.recv(timeout=left))
            if m.get("method") == "Page.loadEventFired":
                return
        raise ScreenshotError(f"{url} did not load within {timeout_s:.0f} s")

    def screenshot(self, tries: int = 5) -> bytes:
        """The page as PNG bytes."""
        for i in range(tries):
            try:
                return base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])
            except ScreenshotError as e:  # a page between documents is not "active"
                if i == tries - 1 or "active page" not in str(e):
                    raise
                time.sleep(0.5)
        raise AssertionError("unreachable")

    def settled_change(self, png: bytes, timeout_s: float, period_s: float = 0.3,
                       ) -> bytes | None:
        """The page once it no longer looks like ``png`` and two screenshots in a row agree
        (each one renders a frame, the dear part under a software rasterizer); None after
        ``timeout_s``."""
        t_end = time.monotonic() + timeout_s
        prev = None
        while time.monotonic() < t_end:
            now = self.screenshot()
            if now != png and now == prev:
                return now
            prev = now
            time.sleep(period_s)
        return None

    def close(self) -> None:
        if self.ws is not None:
            with contextlib.suppress(Exception):
                self.ws.close()
            self.ws = None
        if self.proc is not None:
            stop_process_group(self.proc)
            self.proc = None
        shutil.rmtree(self.profile, ignore_errors=True)

    def __enter__(self) -> HeadlessChromium:
        return self.start() if self.proc is None else self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class Shot:
    """One screenshot: ``name`` (file stem) and the layout it shows."""

    name: str
    blueprint: Any  # rrb.Blueprint


def layouts(mission: dict[str, Any] | None) -> list[Shot]:
    """The dashboard's default layout (its first tab active), then one per other tab with
    that tab active, and the event log in place of the mission panel. (Consecutive shots
    differ: a layout counts as shown once the page changes.)"""
    from .blueprint import RunLayout, layout_blueprint

    run = RunLayout.of(mission)
    shots = [Shot("default", layout_blueprint(run))]
    shots += [Shot(f"tab_{name.lower()}", layout_blueprint(run, i))
              for i, name in enumerate(run.tabs()) if i > 0]
    shots.append(Shot("events", layout_blueprint(run, bottom_tab="events")))
    return shots


def recording_id(rrd: str | Path) -> str:
    """The recording id stored in an ``.rrd`` file."""
    from rerun.chunk import RrdReader

    recs = RrdReader(str(rrd)).recordings()
    if not recs:
        raise ScreenshotError(f"{rrd} holds no recording")
    return recs[0].recording_id


def loaded_fraction(png: bytes) -> float:
    """The fraction of the page in the server's "loaded" colour (:mod:`.serve`)."""
    import io

    from PIL import Image

    from .serve import LOADED_RGB

    a = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)
    return float((np.abs(a - np.array(LOADED_RGB)).max(axis=-1) < 40).mean())


def capture(rrd: str | Path | None, out_dir: str | Path, shots: Sequence[Shot], *,
            load_timeout_s: float = 600.0, shot_timeout_s: float = 240.0,
            chromium: str | None = None) -> list[Path]:
    """Serve ``rrd`` (``None``: no data) to the web viewer and write ``out_dir/<name>.png``
    for each shot, at :data:`SIZE`.

    Raises:
        ScreenshotError: no Chromium, a process did not start, or the recording did not
            load within ``load_timeout_s``.
    """
    import rerun as rr

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rid = recording_id(rrd) if rrd is not None else "empty"
    paths: list[Path] = []
    with RecordingServer(rrd, rid) as server, HeadlessChromium(chromium, LOAD_SIZE) as page:
        page.navigate(server.url(renderer="webgl"))
        t_end = time.monotonic() + load_timeout_s
        while loaded_fraction(page.screenshot()) < 0.2:
            if time.monotonic() > t_end:
                raise ScreenshotError(f"{rrd} did not load in the web viewer within "
                                      f"{load_timeout_s:.0f} s")
            time.sleep(1.0)
        rec = rr.RecordingStream(APPLICATION_ID, recording_id=rid)
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        try:
            rec.connect_grpc(server.grpc_url.replace("/relay", "/proxy"))
            before = page.screenshot()
            for i, shot in enumerate(shots):
                rec.send_blueprint(shot.blueprint, make_active=True)
                rec.flush(timeout_sec=10.0)
                if i == 0:  # the first frame of the dashboard is the dearest: at the small size
                    t_end = time.monotonic() + shot_timeout_s
                    while loaded_fraction(before := page.screenshot()) > 0.05:
                        if time.monotonic() > t_end:
                            raise ScreenshotError(f"the layout {shot.name!r} did not replace "
                                                  f"the loading page in {shot_timeout_s:.0f} s")
                        time.sleep(1.0)
                    page.set_size(*SIZE)
                png = before = page.settled_change(before, shot_timeout_s)
                if png is None:
                    raise ScreenshotError(f"the layout {shot.name!r} did not show within "
                                          f"{shot_timeout_s:.0f} s")
                if loaded_fraction(png) > 0.2:  # still the loading page
                    raise ScreenshotError(f"the layout {shot.name!r} did not replace the "
                                          "loading page")
                path = out / f"{shot.name}.png"
                path.write_bytes(png)
                paths.append(path)
                log.info("screenshot %s", path)
        finally:
            rec.disconnect()
    return paths
