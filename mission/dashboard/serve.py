"""Serve a recording to Rerun's web viewer from a process of its own (for screenshots).

    python -m mission.dashboard.serve [RRD] --web-port P --grpc-port G

Hosts a gRPC relay on 127.0.0.1:G and the web viewer on 127.0.0.1:P, then streams into
the relay, in this order: a loading layout (one image view of ``screenshot/status``), a
red status image at sim time 0, every chunk of ``RRD``'s recording (none without ``RRD``:
the layouts with no data), and a green status image just after the recording's last sim
time. The viewer's time cursor follows the newest data in, so a green page means the
stream has arrived to its end. Runs until SIGTERM or SIGINT.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .paths import TIMELINE
from .recording import APPLICATION_ID

STATUS = "screenshot/status"
LOADING_RGB = (220, 30, 30)
LOADED_RGB = (30, 200, 60)


def status_image(rgb: tuple[int, int, int]) -> rr.Image:
    return rr.Image(np.tile(np.array(rgb, dtype=np.uint8), (8, 8, 1)))


def loading_blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(rrb.Spatial2DView(origin=f"/{STATUS}", name="loading"),
                         rrb.BlueprintPanel(state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="collapsed"))


def _last_time_ns(chunks: list) -> int:
    """The latest ``sim_time`` of the chunks [ns] (0 if none)."""
    last = 0
    for ch in chunks:
        if ch.is_static or TIMELINE not in ch.timeline_names:
            continue
        col = ch.to_record_batch().column(TIMELINE).cast("int64").to_numpy()
        if len(col):
            last = max(last, int(col.max()))
    return last


def serve(rrd: str | Path | None, web_port: int, grpc_port: int,
          recording_id: str = "empty") -> rr.RecordingStream:
    """Start the relay and the web viewer and stream everything (see module docstring)."""
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    url = rec.serve_relay(grpc_port=grpc_port)
    rr.serve_web_viewer(web_port=web_port, open_browser=False, connect_to=url)
    rec.send_blueprint(loading_blueprint(), make_active=True)
    rec.set_time(TIMELINE, duration=0.0)
    rec.log(STATUS, status_image(LOADING_RGB))
    t_end_ns = 0
    if rrd is not None:
        from rerun.chunk import RrdReader

        reader = RrdReader(str(rrd))
        for store in reader.recordings():
            chunks = reader.stream(store=store).to_chunks()
            t_end_ns = max(t_end_ns, _last_time_ns(chunks))
            rec.send_chunks(chunks)
    # temporal, as the data: the relay hands a late viewer static data first
    rec.set_time(TIMELINE, duration=np.timedelta64(t_end_ns + 1, "ns"))
    rec.log(STATUS, status_image(LOADED_RGB))
    rec.flush(timeout_sec=60.0)
    return rec


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rrd", nargs="?", help="the recording (none: the layouts alone)")
    ap.add_argument("--web-port", type=int, required=True)
    ap.add_argument("--grpc-port", type=int, required=True)
    ap.add_argument("--recording-id", default="empty")
    args = ap.parse_args(argv)
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    rec = serve(args.rrd, args.web_port, args.grpc_port, args.recording_id)
    print("serving", flush=True)
    stop.wait()
    rec.disconnect()
    return 0


if __name__ == "__main__":
    sys.exit(main())
