"""The dashboard as a user sees it: a short launched run through CAN (WBC, MPC), its
recording served to Rerun's web viewer and screenshot in headless Chromium (the default
layout, each tab, the event log), every view compared with the same layout with no data.

Without Chromium (Debian package ``chromium``) the render test skips, except in CI
(``CI`` set), where ``.ci/run`` installs it and a skip would hide a broken dashboard.
The panel geometry and the blank test are also checked on synthetic images, fast.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

from mission.dashboard.blueprint import RunLayout, layout_blueprint
from mission.dashboard.panels import (
    CHROME,
    check_separators,
    image,
    shows_data,
    view_rects,
    window,
)
from mission.dashboard.screenshot import CHROMIUM_PACKAGE, SIZE, capture, find_chromium, layouts

RUN_S = 2.5  # sim seconds: a few plans, gait cycles and stats queries


# -- geometry and the blank test on synthetic pictures --------------------------------------
def test_views_tile_the_viewport_without_overlap():
    for tab in RunLayout().tabs():
        placed, seps = view_rects(layout_blueprint(RunLayout(), tab), SIZE)
        area = np.zeros(SIZE[::-1], dtype=int)
        for p in placed:
            assert p.rect.w > 150 and p.rect.h > 100, (tab, p)
            area[p.rect.y0:p.rect.y1, p.rect.x0:p.rect.x1] += 1
        assert area.max() == 1, tab  # no two views overlap
        inside = area[CHROME.top_px:SIZE[1] - CHROME.bottom_px]
        assert inside.mean() > 0.85, tab  # separators, tab bars and a last grid cell aside
        assert seps


def _blank_layout(rng: np.random.Generator) -> np.ndarray:
    """A white page with grey separators where the layout puts them, light grid lines."""
    img = np.full((SIZE[1], SIZE[0], 3), 255, dtype=np.int16)
    img[::40, :] = 240
    img[:, ::55] = 240
    return img + rng.integers(-2, 3, img.shape)


def test_axes_and_legends_alone_are_blank_a_line_across_time_is_not():
    rng = np.random.default_rng(0)
    placed, _ = view_rects(layout_blueprint(RunLayout(), "base"), SIZE)
    plot = next(p for p in placed if p.kind == "TimeSeries")
    empty = _blank_layout(rng)
    r = plot.rect
    # axes: tick labels down the left edge and along the bottom, a cursor line; a legend
    decor = empty.copy()
    decor[r.y0 + 40:r.y1 - 25:30, r.x0 + 5:r.x0 + 40] = 20
    decor[r.y1 - 15:r.y1 - 8, r.x0 + 50:r.x1 - 10:45] = 20
    decor[r.y0 + 30:r.y1 - 22, r.x0 + int(0.7 * r.w)] = 0
    decor[r.y0 + 35:r.y0 + 110, r.x1 - 90:r.x1 - 10] = (60, 120, 200)
    assert not shows_data(decor, empty, plot)[0]
    # a line across the time range
    line = decor.copy()
    xs = np.arange(r.x0 + 50, r.x0 + int(0.7 * r.w))
    ys = (r.y0 + r.h // 2 + 20 * np.sin(xs / 15.0)).astype(int)
    for dy in (0, 1):
        line[ys + dy, xs] = (214, 39, 40)
    ok, cov = shows_data(line, empty, plot)
    assert ok and cov > 0.5
    # a line in the axis margins only does not count either
    w = window(plot)
    margin = decor.copy()
    margin[r.y0 + 40:r.y1 - 25, w.x0 - 30] = (214, 39, 40)
    assert not shows_data(margin, empty, plot)[0]


# -- the real thing -------------------------------------------------------------------------
@pytest.fixture(scope="module")
def chromium() -> str:
    exe = find_chromium()
    if exe is None:
        if os.environ.get("CI"):
            pytest.fail(f"no Chromium in CI: .ci/run installs the Debian package "
                        f"'{CHROMIUM_PACKAGE}'")
        pytest.skip(f"no Chromium: install the Debian package '{CHROMIUM_PACKAGE}'")
    return exe


@pytest.mark.slow
@pytest.mark.render
@pytest.mark.timeout(1500)
def test_every_panel_of_every_tab_shows_data(tmp_path: Path, chromium: str) -> None:
    """hybrid_trot through CAN for RUN_S: no view of the default layout, any tab or the
    event log looks as it does with no data. Screenshots go next to the recording
    (``<run>/screenshots``, the empty layouts in ``screenshots/empty``)."""
    import yaml

    from mission.config import load_mission, replace
    from mission.launcher import Launcher
    from mission.progress import Progress

    cfg = replace(load_mission("hybrid_trot"), duration_s=RUN_S, dashboard=True)
    rep, run_dir = Launcher(cfg, tmp_path, Progress("render", RUN_S, enabled=False)).run()
    assert rep["ok"], rep["failure_reason"]
    mission = yaml.safe_load((Path(run_dir) / "mission.yaml").read_text())
    shots = layouts(mission)
    out = Path(run_dir) / "screenshots"
    t0 = time.monotonic()
    capture(Path(run_dir) / "recording.rrd", out, shots, chromium=chromium)
    capture(None, out / "empty", shots, chromium=chromium)
    print(f"screenshots in {out}: {time.monotonic() - t0:.0f} s")
    blank = []
    for shot in shots:
        data = image((out / f"{shot.name}.png").read_bytes())
        empty = image((out / "empty" / f"{shot.name}.png").read_bytes())
        placed, seps = view_rects(shot.blueprint, SIZE)
        missing = check_separators(empty, seps)
        assert not missing, f"{shot.name}: the viewer laid the views out elsewhere: {missing}"
        for p in placed:
            ok, cov = shows_data(data, empty, p)
            if not ok:
                blank.append(f"{shot.name}: {p.name!r} ({p.kind}, {cov:.0%} of its width)")
    assert not blank, f"blank views (screenshots in {out}):\n" + "\n".join(blank)
