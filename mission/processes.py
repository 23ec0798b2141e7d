"""Child processes of a run: start, watch, stop, with no orphans.

Each child gets its own session (process group) so a terminal's Ctrl-C
reaches only the launcher, which then stops the children in order; each child
also asks the kernel to kill it should the launcher die (PR_SET_PDEATHSIG, set
by the child itself in ``mission.host_process``, since ``preexec_fn`` is
unsafe in a threaded parent).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import IO

from mission.launch import ProcessSpec


class ManagedProcess:
    """One child process hosting the nodes of ``spec``. ``stop()`` is safe twice."""

    def __init__(self, spec: ProcessSpec, run_dir: Path) -> None:
        self.spec = spec
        self.run_dir = run_dir
        self.popen: subprocess.Popen[bytes] | None = None
        self.restarts = 0
        self._log: IO[bytes] | None = None

    def start(self) -> None:
        log_path = self.run_dir / "logs" / f"{self.spec.name}.log"
        self._log = open(log_path, "ab")
        env = dict(os.environ, PYTHONUNBUFFERED="1", RW_LAUNCHER_PID=str(os.getpid()))
        self.popen = subprocess.Popen(
            [sys.executable, "-m", "mission.host_process", str(self.run_dir), self.spec.name],
            stdin=subprocess.DEVNULL, stdout=self._log, stderr=subprocess.STDOUT,
            start_new_session=True, env=env,
        )

    @property
    def pid(self) -> int | None:
        return self.popen.pid if self.popen else None

    def returncode(self) -> int | None:
        return None if self.popen is None else self.popen.poll()

    def _signal_group(self, sig: int) -> None:
        if self.popen is None:
            return
        try:
            os.killpg(self.popen.pid, sig)
        except ProcessLookupError:
            pass

    def wait(self, timeout_s: float) -> bool:
        if self.popen is None:
            return True
        try:
            self.popen.wait(timeout=timeout_s)
            return True
        except subprocess.TimeoutExpired:
            return False

    def stop(self, grace_s: float = 3.0) -> None:
        """Wait ``grace_s`` for a clean exit, then SIGTERM, then SIGKILL the group."""
        if self.popen is not None:
            if not self.wait(grace_s):
                self._signal_group(signal.SIGTERM)
                if not self.wait(2.0):
                    self._signal_group(signal.SIGKILL)
                    self.wait(2.0)
            # Reap anything left in the child's group (e.g. a grandchild).
            self._signal_group(signal.SIGKILL)
        if self._log is not None:
            self._log.close()
            self._log = None

    def kill_now(self) -> None:
        self._signal_group(signal.SIGKILL)
        self.wait(2.0)


def stop_all(procs: list[ManagedProcess], grace_s: float = 3.0) -> None:
    """Stop all children, sharing one grace period."""
    deadline = time.monotonic() + grace_s
    for p in procs:
        p.stop(max(0.0, deadline - time.monotonic()))
