"""The batching helpers every logger shares: sampling on sim time, discrete states, one
series' batch as one ``send_columns``, rotations between the wire's and Rerun's forms."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import rerun as rr

from .paths import TIMELINE


class Sampler:
    """Keeps a sample when at least ``dt`` of sim time passed (always if dt = 0, or when
    time went back, e.g. a restarted plant)."""

    __slots__ = ("dt", "last")

    def __init__(self, dt: float) -> None:
        self.dt, self.last = dt, -math.inf

    @staticmethod
    def at_hz(hz: float) -> Sampler:
        """A sampler at ``hz`` of sim time (0: every sample)."""
        return Sampler(1.0 / hz if hz > 0 else 0.0)

    def take(self, t: float) -> bool:
        if self.dt <= 0.0 or t >= self.last + self.dt - 1e-9 or t < self.last:
            self.last = t
            return True
        return False


class States:
    """Transitions of one discrete signal, flushed as ``StateChange`` columns."""

    __slots__ = ("path", "t", "states", "current")

    def __init__(self, path: str) -> None:
        self.path = path
        self.t: list[float] = []
        self.states: list[str] = []
        self.current: str | None = None

    def set(self, t: float, state: str) -> bool:
        if state == self.current:
            return False
        self.current = state
        self.t.append(t)
        self.states.append(state)
        return True

    def flush(self, rec: rr.RecordingStream) -> int:
        if not self.t:
            return 0
        n = len(self.t)
        rec.send_columns(self.path, indexes=[time_column(self.t)],
                         columns=rr.StateChange.columns(state=self.states))
        self.t, self.states = [], []
        return n


def time_column(t: Sequence[float] | np.ndarray) -> rr.TimeColumn:
    """Sim times [s] as a ``sim_time`` column (a duration)."""
    return rr.TimeColumn(TIMELINE, duration=np.asarray(t, dtype=np.float64))


@dataclass
class CoreCounters:
    messages: dict[str, int] = field(default_factory=dict)
    flushes: int = 0
    rows: int = 0

    def count(self, kind: str) -> None:
        self.messages[kind] = self.messages.get(kind, 0) + 1


class Out:
    """The recording stream with the series already declared (their static look is logged
    once, on first use)."""

    def __init__(self, rec: rr.RecordingStream) -> None:
        self.rec = rec
        self._declared: set[str] = set()

    def series(self, path: str, names: Sequence[str], t: np.ndarray | rr.TimeColumn,
               values: np.ndarray, style: Callable[[], rr.SeriesLines] | None = None) -> int:
        """One series' batch. ``t``: times [s] or a prebuilt column (shared by a batch's
        series); ``style``: the series' static look, built on first use only."""
        if path not in self._declared:
            self.rec.log(path, style() if style else rr.SeriesLines(names=list(names)),
                         static=True)
            self._declared.add(path)
        tc = t if isinstance(t, rr.TimeColumn) else time_column(t)
        self.rec.send_columns(path, indexes=[tc],
                              columns=rr.Scalars.columns(scalars=np.ascontiguousarray(values)))
        return len(values)


def lanes_style(source: str, rgba: tuple[int, int, int, int], width: float,
                ) -> Callable[[], rr.SeriesLines]:
    """The contact schedule's four lanes of one source (one series per leg): step lines
    (a contact holds until the next sample)."""
    from .paths import LEGS

    return lambda: rr.SeriesLines(names=[f"{leg} {source}" for leg in LEGS],
                                  colors=[rgba] * len(LEGS), widths=[width] * len(LEGS),
                                  interpolation_mode="StepAfter")


def lanes(contact: np.ndarray) -> np.ndarray:
    """Contact flags (n, 4) as lane heights: leg i at i (no contact) .. i + 0.8."""
    from .paths import CONTACT_LANE

    return np.arange(contact.shape[1]) + CONTACT_LANE * np.asarray(contact, dtype=np.float64)


def step_style(name: str) -> rr.SeriesLines:
    """A discrete value plotted as a step line."""
    return rr.SeriesLines(names=[name], interpolation_mode="StepAfter")


def coloured(names: Sequence[str], colours: Sequence[tuple[int, int, int, int]],
             width: float = 1.5) -> Callable[[], rr.SeriesLines]:
    """The style of a series whose components have fixed colours (:mod:`.paths`)."""
    return lambda: rr.SeriesLines(names=list(names), colors=list(colours[:len(names)]),
                                  widths=[width] * len(names))


def role(name: str, which: str, step: bool = False) -> Callable[[], rr.SeriesLines]:
    """The style of a truth / estimate / command / reference series."""
    from .paths import ROLE_RGBA

    return lambda: rr.SeriesLines(names=[name], colors=[ROLE_RGBA[which]],
                                  widths=[2.5 if which == "truth" else 1.5],
                                  interpolation_mode="StepAfter" if step else None)


def heading_frame(R: np.ndarray, v_W: np.ndarray) -> np.ndarray:
    """World vectors ``v_W`` (n, 3) in the heading frame (yaw of ``R`` (n, 3, 3) only)."""
    yaw = np.arctan2(R[:, 1, 0], R[:, 0, 0])
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.stack([cy * v_W[:, 0] + sy * v_W[:, 1], -sy * v_W[:, 0] + cy * v_W[:, 1],
                     v_W[:, 2]], -1)


class Trail:
    """A path that grows with sim time, drawn as line strips under ``path``.

    Points are kept at ``dt`` of sim time. Rerun shows an entity's latest row at the time
    cursor, so a row holding the whole path so far at every point would grow the recording
    quadratically. Instead ``path/done`` gets one row per flush (the path before the
    batch, thinned to at most ``max_points`` by dropping every other old point) and
    ``path/recent`` one row per new point (the batch's points up to it, joined to the
    last done point): together, the path up to the cursor at any time.
    """

    def __init__(self, path: str, rgba: tuple[int, int, int, int], radius_m: float, dt: float,
                 max_points: int = 600) -> None:
        self.path, self.rgba, self.radius = path, rgba, radius_m
        self.sampler = Sampler(dt)
        self.max_points = max_points
        self._done: list[tuple[float, float, float]] = []
        self._new_t: list[float] = []
        self._new: list[tuple[float, float, float]] = []

    def add(self, t: float, xyz) -> None:  # noqa: ANN001 (a 3-sequence)
        if self.sampler.take(t):
            self._new_t.append(t)
            self._new.append((float(xyz[0]), float(xyz[1]), float(xyz[2])))

    def flush(self, rec: rr.RecordingStream) -> int:
        if not self._new:
            return 0
        n = 0
        if len(self._done) >= 2:
            rec.send_columns(f"{self.path}/done", indexes=[time_column(self._new_t[:1])],
                             columns=rr.LineStrips3D.columns(
                                 strips=[np.array(self._done)], radii=[self.radius],
                                 colors=[self.rgba]))
            n += 1
        head = self._done[-1:]
        strips = [np.array(head + self._new[:i + 1]) for i in range(len(self._new))]
        k = len(strips)
        rec.send_columns(f"{self.path}/recent", indexes=[time_column(self._new_t)],
                         columns=rr.LineStrips3D.columns(
                             strips=strips, radii=np.full(k, self.radius),
                             colors=np.tile(np.array(self.rgba, dtype=np.uint8), (k, 1)),
                         ).partition(np.ones(k, dtype=np.int64)))
        self._done += self._new
        if len(self._done) > self.max_points:  # thin the old half, keep the recent half
            half = len(self._done) // 2
            self._done = self._done[:half:2] + self._done[half:]
        self._new_t, self._new = [], []
        return n + k
