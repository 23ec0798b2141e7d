"""Keeps the last states of the plant; on the first non-finite state, writes them out."""

from __future__ import annotations

import collections
import logging
from pathlib import Path

import numpy as np

from rwlink.errors import SimulationError

log = logging.getLogger(__name__)


class NanGuard:
    """Ring buffer of (tick, qpos, qvel, ctrl) for ``history`` ticks.

    ``check`` raises SimulationError on a NaN/inf state or when MuJoCo reports
    a bad acceleration (MuJoCo then resets its state itself, which would hide
    the NaN), after writing ``nan_dump.npz`` to ``dump_dir`` (if given).
    """

    def __init__(self, history: int, dump_dir: Path | None, tick_s: float = 0.0) -> None:
        self._buf: collections.deque[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = (
            collections.deque(maxlen=history))
        self.dump_dir = dump_dir
        self.tick_s = tick_s
        self.dump_path: Path | None = None

    def record(self, tick: int, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray) -> None:
        self._buf.append((tick, qpos.copy(), qvel.copy(), ctrl.copy()))

    def check(self, tick: int, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray,
              bad_qacc: bool) -> None:
        finite = np.isfinite(qpos).all() and np.isfinite(qvel).all() and np.isfinite(ctrl).all()
        if finite and not bad_qacc:
            return
        self.record(tick, qpos, qvel, ctrl)
        what = ("non-finite state/command" if not finite
                else "MuJoCo reported a bad (non-finite) state or command and reset it")
        if self.dump_dir is not None:
            self.dump_path = Path(self.dump_dir) / "nan_dump.npz"
            ticks, qp, qv, u = zip(*self._buf, strict=True)
            np.savez(self.dump_path, tick=np.array(ticks), qpos=np.array(qp), qvel=np.array(qv),
                     ctrl=np.array(u))
            log.error("%s at tick %d; last %d states in %s", what, tick, len(ticks),
                      self.dump_path)
        raise SimulationError(f"{what} at tick {tick} (t = {tick * self.tick_s:.4f} s); "
                              f"last states in {self.dump_path or '(not written)'}")
