"""One process of a launch: hosts the nodes the launch description gives it.

Started by the launcher as ``python -m mission.host_process RUN_DIR PROCESS``.
Its output goes to ``RUN_DIR/logs/<process>.log``. SIGTERM or SIGINT asks its
nodes to stop; they close their sessions and the process exits 0.
"""

from __future__ import annotations

import importlib
import json
import logging
import os
import signal
import sys
import threading
from pathlib import Path

from mission.launch import LaunchDescription
from rwlink.config import from_dict, to_dict
from rwlink.node_context import NodeContext
from rwlink.session import request_stop_all

log = logging.getLogger("rollerwalk.host")
SWITCH_INTERVAL_S = 1e-4


def _resolve(entry: str):
    module, _, func = entry.partition(":")
    return getattr(importlib.import_module(module), func)


def _die_with_launcher() -> None:
    """Ask the kernel for SIGKILL when the launcher dies, then check it has not already."""
    launcher = int(os.environ.get("RW_LAUNCHER_PID", "0"))
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    if launcher and os.getppid() != launcher:
        sys.exit(3)


def main(argv: list[str]) -> int:
    _die_with_launcher()
    # Frames and messages arrive on helper threads (CAN readers, Zenoh callbacks) while
    # the node loop runs: with CPython's default 5 ms GIL switch interval a hand-over can
    # wait that long, which in a lockstep chain is paid several times per 2.5 ms tick.
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    run_dir, proc_name = Path(argv[0]), argv[1]
    logging.basicConfig(
        level=logging.INFO, stream=sys.stderr,
        format=f"%(asctime)s {proc_name} %(name)s %(levelname)s: %(message)s",
    )
    launch = LaunchDescription.from_json((run_dir / "launch.json").read_text())
    base = json.loads((run_dir / "context.json").read_text())
    proc = launch.process(proc_name)

    def on_signal(signum: int, _frame: object) -> None:
        request_stop_all(f"signal {signal.Signals(signum).name}")

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)

    failures: list[str] = []

    def run_node(spec) -> None:  # noqa: ANN001
        ctx = from_dict(NodeContext, {
            **base, "node": spec.name, "host": spec.host,
            "schedule": None if spec.schedule is None else
            {"period_ticks": spec.schedule.period_ticks,
             "latency_ticks": spec.schedule.latency_ticks},
            "participants": to_dict(launch.participants),
            "params": spec.params,
        })
        try:
            profile_dir = os.environ.get("RW_PROFILE_DIR")  # developers: cProfile every node
            if profile_dir:
                import cProfile

                with cProfile.Profile() as prof:
                    try:
                        _resolve(spec.entry)(ctx)
                    finally:
                        prof.dump_stats(os.path.join(profile_dir, f"{spec.name}.prof"))
            else:
                _resolve(spec.entry)(ctx)
        except Exception:
            log.exception("node %s failed", spec.name)
            failures.append(spec.name)
            request_stop_all(f"node {spec.name} failed")

    threads = [threading.Thread(target=run_node, args=(n,), name=n.name, daemon=True)
               for n in proc.nodes]
    for t in threads:
        t.start()
    for t in threads:
        while t.is_alive():
            t.join(0.2)  # short joins keep the main thread responsive to signals
    log.info("process %s exits (%s)", proc_name, "failed: " + ", ".join(failures) if failures else "ok")
    return 1 if failures else 0

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
