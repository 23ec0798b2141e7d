"""Per-bus CAN logs in candump ``-L`` format, stamped with sim time.

One file per bus: ``<run dir>/can/<bus>.log`` (LF, RF, LH, RH -- the ids repeat on
every bus, so buses are not mixed in one file). Lines look like::

    (0.002500) LF 203##1070340E2018EF9A509983AC409000000 T

(timestamp = sim time in s at 1 us resolution; ``##<flags>`` marks a CAN FD frame,
flag 1 = bit-rate switch; ``T``/``R`` = sent/received by the logging node.) This is
python-can's :class:`can.CanutilsLogWriter` format, which all of these read::

    python -m can.player -i virtual -c replay --ignore-timestamps runs/<run>/can/LF.log
    python -m can.logconvert runs/<run>/can/LF.log LF.asc
    python -m cantools decode actuator_emulator/protocol/rollerwalk.dbc < runs/<run>/can/LF.log
    can.LogReader("runs/<run>/can/LF.log")   # in Python

(``can.player`` without ``--ignore-timestamps`` replays at the recorded sim-time pace.)
"""

from __future__ import annotations

import copy
import logging
from collections.abc import Iterable, Iterator
from pathlib import Path
from types import TracebackType

import can

from rwlink.errors import ConfigError

from .codec import BUS_NAMES

log = logging.getLogger(__name__)

LOG_SUBDIR = "can"


def log_path(run_dir: Path | str, bus: str) -> Path:
    """Path of the log of ``bus`` in a run folder."""
    if bus not in BUS_NAMES:
        raise ConfigError(f"unknown bus {bus!r}; valid: {BUS_NAMES}")
    return Path(run_dir) / LOG_SUBDIR / f"{bus}.log"


def sim_stamp(sim_time_s: float) -> float:
    """Sim time in s rounded to the log's 1 us resolution (so a read-back compares equal)."""
    return round(sim_time_s * 1e6) / 1e6


class CanRunLog:
    """Writes every bus of a run to its own candump-format log; use as a context manager.

    Not thread-safe per bus: one writer thread per bus (or a lock in the caller).
    """

    def __init__(self, run_dir: Path | str, buses: Iterable[str] = BUS_NAMES) -> None:
        self._writers: dict[str, can.CanutilsLogWriter] = {}
        try:
            for bus in buses:
                path = log_path(run_dir, bus)
                path.parent.mkdir(parents=True, exist_ok=True)
                self._writers[bus] = can.CanutilsLogWriter(path, channel=bus)
        except BaseException:
            self.close()
            raise

    def write(self, bus: str, msg: can.Message, sim_time_s: float, *, rx: bool = True) -> None:
        """Log ``msg`` on ``bus`` at sim time ``sim_time_s`` [s]; ``rx`` = received (else sent)."""
        writer = self._writers.get(bus)
        if writer is None:
            raise ConfigError(f"bus {bus!r} is not logged here; logged: {sorted(self._writers)}")
        if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
            stamped = copy.copy(msg)  # never mutate the caller's message
            stamped.timestamp = sim_stamp(sim_time_s)
            stamped.channel = bus
            stamped.is_rx = rx
            writer.on_message_received(stamped)
            return
        # The data frames of every tick: the line CanutilsLogWriter writes, formatted here
        # without a copy of the message (a third of the per-frame cost of logging).
        ts = sim_stamp(sim_time_s)
        last = writer.last_timestamp
        if last is None:
            writer.last_timestamp = last = ts
        if ts < last:
            ts = last  # as the writer does: never backwards
        if msg.is_fd:
            flags = (1 if msg.bitrate_switch else 0) | (2 if msg.error_state_indicator else 0)
            writer.file.write(f"({ts:f}) {bus} {msg.arbitration_id:03X}##{flags:X}"
                              f"{msg.data.hex().upper()} {'R' if rx else 'T'}\n")
        else:
            writer.file.write(f"({ts:f}) {bus} {msg.arbitration_id:03X}#"
                              f"{msg.data.hex().upper()} {'R' if rx else 'T'}\n")

    def close(self) -> None:
        """Flush and close every file (safe to call twice)."""
        writers, self._writers = self._writers, {}
        for w in writers.values():
            try:
                w.stop()
            except Exception as exc:  # closing the others matters more
                log.warning("closing CAN log failed: %s", exc)

    def __enter__(self) -> CanRunLog:
        return self

    def __exit__(
        self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def read_log(path: Path | str) -> Iterator[can.Message]:
    """The frames of a log written by :class:`CanRunLog` (python-can's reader)."""
    reader = can.LogReader(path)
    try:
        yield from reader
    finally:
        reader.stop()
