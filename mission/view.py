"""``rollerwalk view RUN_DIR``: a run's recording in the Rerun viewer, native, in a browser
(``--web``) or as screenshots without any display (``--screenshot DIR``)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
import urllib.parse
import urllib.request
from pathlib import Path
from typing import Any

RECORDING = "recording.rrd"
DEFAULT_WEB_PORT = 9090
DEFAULT_GRPC_PORT = 9876


class NoDisplayError(RuntimeError):
    """The native viewer needs a display and there is none."""


def has_display() -> bool:
    """Whether a native window can open: on Linux an X11 or Wayland display is set."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def no_display_message(web_hint: str) -> str:
    return ("no display: DISPLAY and WAYLAND_DISPLAY are unset, so the native Rerun viewer "
            f"cannot open a window. Use {web_hint} and open the printed address in a "
            "browser (or forward it over ssh -L).")


def recording_path(run_dir: str | Path) -> Path:
    """The recording of a run folder (or the .rrd file itself).

    Raises:
        FileNotFoundError: no recording there.
    """
    p = Path(run_dir)
    rrd = p if p.suffix == ".rrd" else p / RECORDING
    if not rrd.is_file():
        raise FileNotFoundError(f"no recording at {rrd}")
    return rrd


def run_mission(run_dir: str | Path) -> dict[str, Any] | None:
    """The resolved mission of a run folder (its ``mission.yaml``), or None."""
    p = Path(run_dir)
    path = (p.parent if p.suffix == ".rrd" else p) / "mission.yaml"
    if not path.is_file():
        return None
    import yaml

    return yaml.safe_load(path.read_text())


def rerun_cli() -> list[str]:
    """The ``rerun`` CLI next to this Python, on PATH, or ``python -m rerun``."""
    exe = Path(sys.executable).with_name("rerun")
    if exe.is_file():
        return [str(exe)]
    found = shutil.which("rerun")
    if found:
        return [found]
    return [sys.executable, "-m", "rerun"]


def viewer_command(rrd: Path) -> list[str]:
    """The command that opens ``rrd`` in the native viewer."""
    return [*rerun_cli(), str(rrd)]


def view(run_dir: str | Path, wait: bool = False) -> subprocess.Popen:
    """Open ``run_dir/recording.rrd`` in a spawned native viewer (its blueprint included).

    Returns the viewer process; with ``wait`` blocks until the viewer is closed.

    Raises:
        FileNotFoundError: no recording.
        NoDisplayError: no display to open a window on.
    """
    cmd = viewer_command(recording_path(run_dir))
    if not has_display():
        raise NoDisplayError(no_display_message(f"rollerwalk view {run_dir} --web"))
    proc = subprocess.Popen(cmd, start_new_session=not wait)
    if wait:
        proc.wait()
    return proc


class WebViewer:
    """``rerun --serve-web`` over one recording (its own blueprint included): the web
    viewer on 127.0.0.1:``web_port`` and the recording's gRPC relay on ``grpc_port``.
    Context manager; :meth:`close` (the viewer process and its children) is safe twice."""

    def __init__(self, rrd: str | Path, web_port: int = DEFAULT_WEB_PORT,
                 grpc_port: int = DEFAULT_GRPC_PORT) -> None:
        self.rrd = Path(rrd)
        self.web_port, self.grpc_port = web_port, grpc_port
        self.proc: subprocess.Popen | None = None
        self._log = tempfile.TemporaryFile()

    @property
    def url(self) -> str:
        """The address to open in a browser."""
        q = urllib.parse.urlencode({"url": f"rerun+http://127.0.0.1:{self.grpc_port}/proxy"})
        return f"http://127.0.0.1:{self.web_port}/?{q}"

    def start(self, timeout_s: float = 30.0) -> WebViewer:
        cmd = [*rerun_cli(), "--serve-web", "--web-viewer-port", str(self.web_port),
               "--port", str(self.grpc_port), str(self.rrd)]
        self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=self._log,
                                     stderr=subprocess.STDOUT, start_new_session=True,
                                     env={**os.environ, "RERUN_ANALYTICS": "0"})
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                self._log.seek(0)
                out = self._log.read().decode(errors="replace")[-2000:]
                self.proc = None
                raise RuntimeError(f"rerun --serve-web stopped at start: {out}")
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{self.web_port}/", timeout=1.0):
                    return self
            except OSError:
                time.sleep(0.2)
        self.close()
        raise RuntimeError(f"the web viewer did not answer on port {self.web_port} in "
                           f"{timeout_s:.0f} s")

    def wait(self) -> int:
        """Block until the viewer process ends (or Ctrl-C); its exit code."""
        return self.proc.wait() if self.proc else 0

    def close(self) -> None:
        if self.proc is not None:
            from mission.dashboard.screenshot import stop_process_group

            stop_process_group(self.proc)
            self.proc = None
        self._log.close()

    def __enter__(self) -> WebViewer:
        return self.start() if self.proc is None else self

    def __exit__(self, *exc: object) -> None:
        self.close()


def screenshots(run_dir: str | Path, out_dir: str | Path) -> list[Path]:
    """The dashboard's default layout and each tab as PNGs in ``out_dir`` (headless
    Chromium; see :mod:`mission.dashboard.screenshot`)."""
    from mission.dashboard.screenshot import capture, layouts

    return capture(recording_path(run_dir), out_dir, layouts(run_mission(run_dir)))
