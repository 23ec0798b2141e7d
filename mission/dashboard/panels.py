"""Where each view of a layout lands in a screenshot, and whether it shows any data.

The viewer lays a blueprint out as ``egui_tiles`` does: a linear container splits its
extent, less one-pixel separators, by its shares; a grid into equal cells; a tab
container shows its active child under a tab bar. :func:`view_rects` repeats that for
the web viewer's chrome at :data:`CHROME` and :func:`check_separators` holds the result
to the separators drawn in a screenshot, so that a viewer that lays out differently
fails loudly instead of comparing the wrong pixels.

A view shows data when, inside its plot window (less its title bar, axis labels and the
legend strip right of the time cursor), the screenshot differs from the same layout with
no data (:func:`shows_data`) over a good part of the window's width: a line across time,
bars, a scene, text. Axes, grid lines and legends alone do not.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .blueprint import LEGEND_MARGIN


@dataclass(frozen=True)
class Chrome:
    """The web viewer's frame around the layout [px] (Rerun 0.2x light theme)."""

    top_px: int = 36          # the top bar and its separator
    bottom_px: int = 29       # the collapsed time panel and its separator
    tab_bar_px: int = 27      # a tab container's bar
    separator_px: int = 1
    separator_rgb: tuple[int, int, int] = (223, 223, 223)


CHROME = Chrome()


@dataclass(frozen=True)
class Rect:
    """Pixels [x0, x1) x [y0, y1)."""

    x0: int
    y0: int
    x1: int
    y1: int

    @property
    def w(self) -> int:
        return self.x1 - self.x0

    @property
    def h(self) -> int:
        return self.y1 - self.y0

    def inset(self, left: int = 0, top: int = 0, right: int = 0, bottom: int = 0) -> Rect:
        return Rect(self.x0 + left, self.y0 + top, max(self.x0 + left, self.x1 - right),
                    max(self.y0 + top, self.y1 - bottom))


@dataclass(frozen=True)
class Placed:
    """A view and where it is: ``rect``; ``kind``: its class ("TimeSeries", "3D", ...)."""

    name: str
    kind: str
    rect: Rect


def _split(lo: float, hi: float, shares: list[float], sep: int) -> list[tuple[float, float]]:
    n = len(shares)
    total = sum(shares)
    avail = hi - lo - sep * (n - 1)
    out, a = [], lo
    for s in shares:
        b = a + avail * s / total
        out.append((a, b))
        a = b + sep
    return out


class _Layout:
    def __init__(self, chrome: Chrome) -> None:
        self.chrome = chrome
        self.placed: list[Placed] = []
        self.separators: list[tuple[str, float, float, float]] = []  # (h|v, at, from, to)

    def place(self, part: Any, x0: float, y0: float, x1: float, y1: float) -> None:
        c = self.chrome
        if hasattr(part, "class_identifier"):  # a view
            self.placed.append(Placed(str(part.name), str(part.class_identifier),
                                      Rect(math.ceil(x0), math.ceil(y0), int(x1), int(y1))))
            return
        kind = str(part.kind).rsplit(".", 1)[-1]
        children = list(part.contents or [])
        if not children:
            return
        if kind == "Tabs":
            self.place(children[int(part.active_tab or 0)], x0, y0 + c.tab_bar_px, x1, y1)
        elif kind == "Horizontal":
            spans = _split(x0, x1, list(part.column_shares or [1.0] * len(children)),
                           c.separator_px)
            for child, (a, b) in zip(children, spans, strict=True):
                self.place(child, a, y0, b, y1)
            self.separators += [("v", b, y0, y1) for _, b in spans[:-1]]
        elif kind == "Vertical":
            spans = _split(y0, y1, list(part.row_shares or [1.0] * len(children)),
                           c.separator_px)
            for child, (a, b) in zip(children, spans, strict=True):
                self.place(child, x0, a, x1, b)
            self.separators += [("h", b, x0, x1) for _, b in spans[:-1]]
        elif kind == "Grid":
            cols = int(part.grid_columns or math.ceil(math.sqrt(len(children))))
            rows = math.ceil(len(children) / cols)
            xs = _split(x0, x1, [1.0] * cols, c.separator_px)
            ys = _split(y0, y1, [1.0] * rows, c.separator_px)
            for i, child in enumerate(children):
                (a, b), (p, q) = xs[i % cols], ys[i // cols]
                self.place(child, a, p, b, q)
            self.separators += [("v", b, y0, y1) for _, b in xs[:-1]]
            self.separators += [("h", q, x0, x1) for _, q in ys[:-1]]
        else:
            raise ValueError(f"container kind {kind!r}; known: Tabs, Horizontal, Vertical, Grid")


def view_rects(blueprint: Any, size: tuple[int, int], chrome: Chrome = CHROME,
               ) -> tuple[list[Placed], list[tuple[str, float, float, float]]]:
    """The views on screen for ``blueprint`` (an ``rrb.Blueprint``) at ``size`` (w, h) and
    the separators between them: (``"h"`` or ``"v"``, position, from, to) [px]."""
    w, h = size
    lay = _Layout(chrome)
    lay.place(blueprint.root_container, 0, chrome.top_px, w, h - chrome.bottom_px)
    return lay.placed, lay.separators


def image(png: bytes) -> np.ndarray:
    """A PNG as an (h, w, 3) int16 array."""
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


def check_separators(empty: np.ndarray, separators: list[tuple[str, float, float, float]],
                     chrome: Chrome = CHROME, tol_px: int = 2) -> list[str]:
    """Separators the layout expects but the screenshot ``empty`` does not draw within
    ``tol_px`` (on at least half their length): empty if the geometry holds."""
    sep = np.all(empty == np.array(chrome.separator_rgb), axis=-1)
    missing = []
    for o, at, a, b in separators:
        lo, hi = int(round(at)) - tol_px, int(round(at)) + tol_px + 1
        a, b = int(a) + 30, int(b) - 30  # away from the crossings and the title bars
        if b <= a:
            continue
        band = sep[lo:hi, a:b] if o == "h" else sep[a:b, lo:hi].T
        if band.any(axis=0).mean() < 0.5:
            missing.append(f"{'horizontal' if o == 'h' else 'vertical'} separator at {at:.0f} px "
                           f"({a}..{b})")
    return missing


def window(p: Placed) -> Rect:
    """The part of a view where its data is drawn: less the title bar, the axis labels
    and, for plots, the legend strip right of the time cursor."""
    r = p.rect.inset(left=48, top=30, right=6, bottom=22)
    if p.kind in ("TimeSeries", "StateTimeline"):
        r = r.inset(right=int(r.w * LEGEND_MARGIN / (1.0 + LEGEND_MARGIN)) + 4)
    return r


def coverage(data: np.ndarray, empty: np.ndarray, r: Rect, threshold: int = 40) -> float:
    """The fraction of ``r``'s columns where ``data`` differs from ``empty`` (by more than
    ``threshold`` in a channel) in at least one pixel: a flat line one pixel thick counts."""
    d = np.abs(data[r.y0:r.y1, r.x0:r.x1] - empty[r.y0:r.y1, r.x0:r.x1]).max(axis=-1)
    if d.size == 0:
        return 0.0
    return float((d > threshold).any(axis=0).mean())


def shows_data(data: np.ndarray, empty: np.ndarray, p: Placed, min_coverage: float = 0.25,
               ) -> tuple[bool, float]:
    """(whether view ``p`` shows data, its coverage): see the module docstring."""
    c = coverage(data, empty, window(p))
    return c >= min_coverage, c
