"""Opening the dashboard's recording stream: an ``.rrd`` file, optionally a live viewer."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Literal

import rerun as rr
import rerun.blueprint as rrb

log = logging.getLogger(__name__)

APPLICATION_ID = "rollerwalk"
Viewer = Literal["none", "spawn", "serve"]
DEFAULT_GRPC_PORT = 9876


def open_recording(rrd_path: str | Path, recording_id: str | None = None, *,
                   blueprint: rrb.BlueprintLike | None = None, viewer: Viewer = "none",
                   grpc_port: int = DEFAULT_GRPC_PORT, web_port: int | None = None,
                   ) -> tuple[rr.RecordingStream, str | None]:
    """A recording stream writing ``rrd_path`` (and, with ``viewer``, a live viewer).

    * ``"none"``: the file only (tests, headless runs).
    * ``"spawn"``: also spawns a native viewer (``rerun`` executable) on ``grpc_port``.
    * ``"serve"``: also serves the stream over gRPC on 127.0.0.1:``grpc_port``
      (``rerun rerun+http://127.0.0.1:<port>/proxy`` connects; with ``web_port`` a web
      viewer is served too).

    Only the ``sim_time`` timeline the caller sets is used: Rerun's automatic wall-clock
    ``log_time`` and ``log_tick`` timelines are disabled. Returns (stream, url of the
    live stream or None). Close with :func:`close_recording`.
    """
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    sinks: list = [rr.FileSink(str(rrd_path))]
    url: str | None = None
    if viewer == "spawn":
        rr.spawn(port=grpc_port, connect=False, recording=rec)
        url = f"rerun+http://127.0.0.1:{grpc_port}/proxy"
        sinks.append(rr.GrpcSink(url))
    elif viewer == "serve":
        sinks.append(rr.GrpcServerSink(bind_ip="127.0.0.1", port=grpc_port))
        url = f"rerun+http://127.0.0.1:{grpc_port}/proxy"
    elif viewer != "none":
        raise ValueError(f"viewer={viewer!r}; valid: none, spawn, serve")
    rec.set_sinks(*sinks, default_blueprint=blueprint)
    if viewer == "serve" and web_port is not None:
        rr.serve_web_viewer(web_port=web_port, open_browser=False, connect_to=url)
    if url:
        log.info("live dashboard at %s", url)
    return rec, url


def close_recording(rec: rr.RecordingStream) -> None:
    """Flush everything to the sinks and finish the file (footer written)."""
    try:
        rec.flush(timeout_sec=10.0)
    finally:
        rec.disconnect()
