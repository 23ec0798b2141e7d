"""Helpers to launch real runs (subprocesses) from tests."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil

ROLLERWALK = [sys.executable, "-m", "mission.cli"]


def launch(out: Path, *args: str, env: dict[str, str] | None = None) -> subprocess.Popen[bytes]:
    return subprocess.Popen([*ROLLERWALK, "run", *args, "--out", str(out), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env)


def finish(proc: subprocess.Popen[bytes], timeout_s: float = 90.0) -> tuple[int, str]:
    out, _ = proc.communicate(timeout=timeout_s)
    return proc.returncode, out.decode(errors="replace")


def run_dir(out: Path) -> Path:
    dirs = [d for d in out.iterdir() if d.is_dir()]
    assert len(dirs) == 1, dirs
    return dirs[0]


def report(out: Path) -> dict:
    return json.loads((run_dir(out) / "report.json").read_text())


def wait_running(out: Path, proc: subprocess.Popen[bytes], timeout_s: float = 60.0) -> Path:
    """Wait until the run's plant is past its first ticks; return the run folder."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert proc.poll() is None, finish(proc)[1]
        dirs = [d for d in out.iterdir() if d.is_dir()] if out.exists() else []
        if dirs:
            for p in run_processes(dirs[0]):
                if "world-plant" in " ".join(p.cmdline()):
                    log = dirs[0] / "logs" / "world-plant.log"
                    if log.exists() and "robot description" in log.read_text():
                        time.sleep(1.5)  # past start-up, into the ticks
                        return dirs[0]
        time.sleep(0.1)
    raise AssertionError("run did not start")


def run_processes(rdir: Path) -> list[psutil.Process]:
    """Every process on the machine that belongs to the run folder ``rdir``."""
    found = []
    for p in psutil.process_iter(["cmdline"]):
        try:
            if str(rdir) in " ".join(p.info["cmdline"] or []):
                found.append(p)
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            pass
    return found


def node_process(rdir: Path, process_name: str) -> psutil.Process:
    for p in run_processes(rdir):
        if p.cmdline()[-1] == process_name:
            return p
    raise AssertionError(f"no process {process_name}")


def sigint(proc: subprocess.Popen[bytes]) -> None:
    os.kill(proc.pid, signal.SIGINT)
