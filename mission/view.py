"""``rollerwalk view RUN_DIR``: open a run's recording in the Rerun viewer."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

RECORDING = "recording.rrd"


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


def viewer_command(rrd: Path) -> list[str]:
    """The command that opens ``rrd``: the ``rerun`` CLI next to this Python, on PATH,
    or ``python -m rerun``."""
    exe = Path(sys.executable).with_name("rerun")
    if exe.is_file():
        return [str(exe), str(rrd)]
    found = shutil.which("rerun")
    if found:
        return [found, str(rrd)]
    return [sys.executable, "-m", "rerun", str(rrd)]


def view(run_dir: str | Path, wait: bool = False) -> subprocess.Popen:
    """Open ``run_dir/recording.rrd`` in a spawned native viewer (its blueprint included).

    Returns the viewer process; with ``wait`` blocks until the viewer is closed.
    """
    cmd = viewer_command(recording_path(run_dir))
    proc = subprocess.Popen(cmd, start_new_session=not wait)
    if wait:
        proc.wait()
    return proc
