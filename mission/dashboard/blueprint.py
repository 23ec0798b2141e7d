"""The dashboard's layout, sent with every recording (``default_blueprint``), laid out for
the run it records (:class:`RunLayout`).

Left: the robot in 3D, followed by the camera (robot, terrain, contacts, rolling
directions, the true and estimated base paths; the estimator's base, contact forces and
terrain normal; the MPC plan's base and CoM trajectories and contact forces), under it the
whole course from above, the gait diagram (per-leg stance/swing lanes, truth) and the
contact schedule (estimated vs planned vs true contact per leg). Right: tabs of time series
(locomotion, open by default; base, legs, IMU, drives, CAN, nodes) and, under them, the
mission panel and its event log.

A panel is left out only when the run cannot have its data: the MPC's without a planner,
the drives and CAN tabs with ideal actuators. (The locomotion loop publishes its state
with either controller.)

Every time axis ends ``legend_margin`` of the run's duration after the time cursor, the
same for all plots so that they line up: the legends sit in that empty strip on the
right instead of over the data. Plots whose series are told apart by a fixed colour code
(x / y / z and joint colours, :mod:`.paths`) have no legend.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from . import paths as c

#: The tab names, in order (``active_tab`` may name one).
TAB_NAMES = ("locomotion", "base", "legs", "IMU", "drives", "CAN", "nodes")
#: Fraction of the run's duration every time axis extends past the cursor (legends there).
LEGEND_MARGIN = 0.3
#: The follow camera's direction from the base, in the start heading's frame: behind, to
#: the left and above (its distance is ``paths.FOLLOW_DISTANCE_M``).
FOLLOW_EYE_M = (-1.7, -1.6, 1.0)
FIELD_OF_VIEW_Y_RAD = math.radians(55.0)  # Rerun's default 3D camera
COURSE_MIN_HALF_M = (4.0, 1.5)  # the course view spans at least 8 m x 3 m


@dataclass(frozen=True)
class RunLayout:
    """What a run can show, and where its cameras look.

    planner: an MPC plans; can: the drives are emulated behind CAN (not ideal actuators); duration_s: the
    run's sim time; start_m: the base's start position (on the ground under it, plus the
    stand height); start_yaw_rad; course_lo_m / course_hi_m: the (x, y) box of the
    course (terrain features and the commanded path from the start)."""

    planner: bool = True
    can: bool = True
    duration_s: float = 10.0
    start_m: tuple[float, float, float] = (0.0, 0.0, 0.55)
    start_yaw_rad: float = 0.0
    course_lo_m: tuple[float, float] = (-3.0, -3.0)
    course_hi_m: tuple[float, float] = (3.0, 3.0)

    @staticmethod
    def of(mission: dict[str, Any] | None) -> RunLayout:
        """The layout of a resolved mission (``None``: every panel)."""
        if not mission:
            return RunLayout()
        from .terrain import course_box, elements_from_mission

        controller = mission.get("controller") or {}
        start = (mission.get("plant") or {}).get("start") or {}
        x0, y0 = float(start.get("x_m", 0.0)), float(start.get("y_m", 0.0))
        yaw0 = math.radians(float(start.get("yaw_deg", 0.0)))
        duration = float(mission.get("duration_s", 10.0))
        path = commanded_path(controller.get("command") or {}, (x0, y0, yaw0), duration)
        elements = elements_from_mission(mission)
        lo, hi, z0 = course_box(elements, path, (x0, y0))
        return RunLayout(
            planner=bool((mission.get("planner") or {}).get("enabled", False)),
            can=mission.get("actuators", "emulated") == "emulated", duration_s=duration,
            start_m=(x0, y0, z0 + 0.55), start_yaw_rad=yaw0, course_lo_m=lo, course_hi_m=hi)

    def tabs(self) -> tuple[str, ...]:
        """The tabs this run shows, in order."""
        return tuple(t for t in TAB_NAMES if self.can or t not in ("drives", "CAN"))


def commanded_path(command: dict[str, Any], start: tuple[float, float, float],
                   duration_s: float, dt_s: float = 0.1) -> np.ndarray:
    """Where the scripted command alone would take the base: (n, 2) [m], a unicycle from
    ``start`` (x, y, yaw) under the piecewise-linear keyframes (``CommandProfile``)."""
    kf = command.get("keyframes") or []
    t = np.arange(0.0, duration_s + dt_s, dt_s)
    if not kf:
        return np.array([start[:2]])
    kt = [float(k.get("t_s", 0.0)) for k in kf]
    v = np.interp(t, kt, [float(k.get("forward_mps", 0.0)) for k in kf])
    w = np.interp(t, kt, [float(k.get("yaw_rate_radps", 0.0)) for k in kf])
    v[t < kt[0]] = 0.0
    w[t < kt[0]] = 0.0
    yaw = start[2] + np.concatenate([[0.0], np.cumsum(w[:-1] * dt_s)])
    x = start[0] + np.concatenate([[0.0], np.cumsum(v[:-1] * np.cos(yaw[:-1]) * dt_s)])
    y = start[1] + np.concatenate([[0.0], np.cumsum(v[:-1] * np.sin(yaw[:-1]) * dt_s)])
    return np.stack([x, y], -1)


# -- time series ---------------------------------------------------------------------------
class _Plots:
    """Time series views of one run: a shared time axis and legend placement."""

    def __init__(self, run: RunLayout) -> None:
        margin = LEGEND_MARGIN * run.duration_s
        self.axis = rrb.TimeAxis(link="Independent", view_range=rr.TimeRange(
            start=rrb.TimeRangeBoundary.infinite(),
            end=rrb.TimeRangeBoundary.cursor_relative(seconds=margin)))

    def ts(self, name: str, *paths: str, legend: bool = True,
           y_range: tuple[float, float] | None = None) -> rrb.TimeSeriesView:
        """A plot of these entities (a path ending in ``/**``: its subtree)."""
        return rrb.TimeSeriesView(
            name=name, origin="/", contents=[f"+ /{q}" for q in paths], axis_x=self.axis,
            axis_y=rrb.ScalarAxis(range=y_range, zoom_lock=False) if y_range else None,
            plot_legend=rrb.PlotLegend(rrb.Corner2D.RightTop, visible=legend))

    def states(self, name: str, origin: str) -> rrb.StateTimelineView:
        return rrb.StateTimelineView(name=name, origin=f"/{origin}", time_view=self.axis)


def locomotion_tab(run: RunLayout, plots: _Plots) -> rrb.Container:
    """The locomotion loop (LocomotionState) against ground truth; the MPC's status."""
    ts = plots.ts
    views = [
        ts("forward speed [m/s]", f"{c.TS_BASE}/forward_speed/**"),
        ts("yaw rate [rad/s]", f"{c.TS_BASE}/yaw_rate/**"),
        ts("estimator error |est - truth|", f"{c.TS_LOCO}/estimator_error/**"),
        ts("WBC solve [ms]", f"{c.TS_LOCO}/solve_ms", legend=False),
        ts("controller mode, QP failures", f"{c.TS_LOCO}/mode", f"{c.TS_LOCO}/qp_failures"),
    ]
    if run.planner:
        views += [ts("MPC solve [ms]", f"{c.TS_PLANNER}/solve_ms", legend=False),
                  ts("MPC plan ok, SQP iterations", f"{c.TS_PLANNER}/status_ok",
                     f"{c.TS_PLANNER}/iterations")]
    return rrb.Grid(*views, name="locomotion", grid_columns=2)


def base_tab(run: RunLayout, plots: _Plots) -> rrb.Container:
    """Ground truth of the base (x / y / z and roll / pitch / yaw: red, green, blue)."""
    ts = plots.ts
    return rrb.Grid(
        ts("velocity, heading frame [m/s]", f"{c.TS_BASE}/velocity/truth", legend=False),
        ts("yaw rate [rad/s]", f"{c.TS_BASE}/yaw_rate/truth", legend=False),
        ts("height above terrain [m]", f"{c.TS_BASE}/height/truth", legend=False),
        ts("roll, pitch, yaw [deg]", f"{c.TS_BASE}/attitude", legend=False),
        ts("position [m]", f"{c.TS_BASE}/position", legend=False),
        ts("angular velocity, base [rad/s]", f"{c.TS_BASE}/angular_velocity", legend=False),
        name="base", grid_columns=2)


def legs_tab(run: RunLayout, plots: _Plots) -> rrb.Container:
    """Per leg (a row): joint positions vs desired, torques, wheel speed vs desired
    (HAA red, HFE green, KFE blue, wheel grey; desired thin)."""
    rule = c.TS_DRIVES if run.can else c.TS_COMMAND
    views = []
    for leg in c.LEGS:
        views += [
            plots.ts(f"{leg} q, q_des [rad]", f"{c.TS_LEGS}/{leg}/q", f"{rule}/{leg}/q_des",
                     legend=False),
            plots.ts(f"{leg} torque [N m]", f"{c.TS_LEGS}/{leg}/tau", legend=False),
            plots.ts(f"{leg} wheel, des [rad/s]", f"{c.TS_LEGS}/{leg}/wheel_speed",
                     f"{rule}/{leg}/wheel_speed_des", legend=False),
        ]
    return rrb.Grid(*views, name="legs", grid_columns=3)


def imu_tab(run: RunLayout, plots: _Plots) -> rrb.Container:
    return rrb.Vertical(plots.ts("IMU specific force [m/s^2]", f"{c.TS_IMU}/accel", legend=False),
                        plots.ts("IMU angular rate [rad/s]", f"{c.TS_IMU}/gyro", legend=False),
                        name="IMU")


def drives_tab(run: RunLayout, plots: _Plots) -> rrb.Container:
    """Per bus (a row): the joint rule each drive applies (HAA red, HFE green, KFE blue,
    wheel grey)."""
    views = []
    for bus in c.LEGS:
        views += [plots.ts(f"{bus} tau_ff [N m]", f"{c.TS_DRIVES}/{bus}/tau_ff", legend=False),
                  plots.ts(f"{bus} kp [N m/rad]", f"{c.TS_DRIVES}/{bus}/kp", legend=False),
                  plots.ts(f"{bus} kd [N m s/rad]", f"{c.TS_DRIVES}/{bus}/kd", legend=False)]
    return rrb.Grid(*views, name="drives", grid_columns=3)


def can_tab(run: RunLayout, plots: _Plots) -> rrb.Container:
    """Per bus: load, malformed frames, late commands, and its drives' worst state, active
    errors and hottest winding (the drive emulators' stats, queried every 2 s)."""
    ts = plots.ts
    return rrb.Grid(
        ts("bus load [%]", f"{c.TS_CAN}/load_pct/**"),
        ts("malformed frames", f"{c.TS_CAN}/errors/**"),
        ts("late commands", f"{c.TS_CAN}/dropped/**"),
        ts("worst drive state (2 = on)", f"{c.TS_HEALTH}/state/**"),
        ts("active drive errors", f"{c.TS_HEALTH}/errors/**"),
        ts("hottest winding [degC]", f"{c.TS_HEALTH}/temperature_c/**"),
        grid_columns=2, name="CAN")


def nodes_tab(run: RunLayout, plots: _Plots) -> rrb.Container:
    ts = plots.ts
    return rrb.Vertical(
        plots.states("node states", c.NODES),
        rrb.Grid(
            ts("rate [Hz]", f"{c.TS_NODES}/rate_hz/**"),
            ts("deadline misses", f"{c.TS_NODES}/deadline_misses/**",
               f"{c.TS_NODES}/deadline_misses_at_plant/**"),
            ts("decode errors", f"{c.TS_NODES}/decode_errors/**"),
            ts("solve p99 [ms]", f"{c.TS_NODES}/solve_ms_p99/**"),
            grid_columns=2),
        row_shares=[1.3, 2], name="nodes")


TABS = {"locomotion": locomotion_tab, "base": base_tab, "legs": legs_tab, "IMU": imu_tab,
        "drives": drives_tab, "CAN": can_tab, "nodes": nodes_tab}


def contact_schedule_view(plots: _Plots) -> rrb.TimeSeriesView:
    """Per leg i a lane i .. i + 0.8: true contact (wide green), contact planned for the
    plan's first node (orange) and estimated contact (thin blue)."""
    return rrb.TimeSeriesView(
        name="contacts LF 0, RF 1, LH 2, RH 3", origin=f"/{c.CONTACT_SCHEDULE}",
        contents=["+ $origin/**"], axis_x=plots.axis,
        axis_y=rrb.ScalarAxis(range=(-0.2, len(c.LEGS)), zoom_lock=True),
        plot_legend=rrb.PlotLegend(visible=False))


# -- 3D ------------------------------------------------------------------------------------
def follow_view(run: RunLayout) -> rrb.Spatial3DView:
    """Everything under ``world``, the camera following the true base from behind."""
    cy, sy = math.cos(run.start_yaw_rad), math.sin(run.start_yaw_rad)
    dx, dy, dz = FOLLOW_EYE_M
    x0, y0, z0 = run.start_m
    eye = (x0 + cy * dx - sy * dy, y0 + sy * dx + cy * dy, z0 + dz)
    return rrb.Spatial3DView(
        name="robot", origin=f"/{c.WORLD}", contents=["+ $origin/**"],
        eye_controls=rrb.EyeControls3D(position=eye, look_target=(x0, y0, z0 - 0.15),
                                       eye_up=(0.0, 0.0, 1.0),
                                       tracking_entity=f"/{c.FOLLOW}"))


def course_view(run: RunLayout, aspect: float) -> rrb.Spatial3DView:
    """The whole course from above (x to the right), for a view ``aspect`` wide : high."""
    (xl, yl), (xh, yh) = run.course_lo_m, run.course_hi_m
    cx, cy = (xl + xh) / 2, (yl + yh) / 2
    t = math.tan(FIELD_OF_VIEW_Y_RAD / 2)
    # at least a few robot lengths across, however short the course
    hx, hy = max((xh - xl) / 2, COURSE_MIN_HALF_M[0]), max((yh - yl) / 2, COURSE_MIN_HALF_M[1])
    h = max(hx / (aspect * t), hy / t)
    return rrb.Spatial3DView(
        name="course", origin=f"/{c.WORLD}",
        contents=["+ $origin/**", f"- /{c.WHEEL_DIRECTIONS}", f"- /{c.CONTACTS}",
                  f"- /{c.FOLLOW}"],
        eye_controls=rrb.EyeControls3D(position=(cx, cy - 1e-3 * h, h), look_target=(cx, cy, 0.0),
                                       eye_up=(0.0, 1.0, 0.0)))


# -- the whole layout ------------------------------------------------------------------------
#: Row shares of the left column (robot, course, gait, contacts) and the columns' shares;
#: COURSE_ASPECT is the course view's width : height at 1600 x 1000 with these shares.
LEFT_ROWS = (3.6, 1.6, 2.0, 1.8)
COLUMNS = (1.05, 1.0)
COURSE_ASPECT = 4.9


BOTTOM_TABS = ("mission", "events")


def dashboard_blueprint(mission: dict[str, Any] | None = None,
                        active_tab: int | str = 0) -> rrb.Blueprint:
    """The layout of a run (``None``: every panel); ``active_tab``: the tab shown, by index
    into :meth:`RunLayout.tabs` or by name."""
    return layout_blueprint(RunLayout.of(mission), active_tab)


def layout_blueprint(run: RunLayout, active_tab: int | str = 0,
                     bottom_tab: str = "mission") -> rrb.Blueprint:
    """The layout of a :class:`RunLayout` (see :func:`dashboard_blueprint`);
    ``bottom_tab``: the panel under the tabs, one of :data:`BOTTOM_TABS`."""
    if bottom_tab not in BOTTOM_TABS:
        raise ValueError(f"bottom_tab={bottom_tab!r}; valid: {', '.join(BOTTOM_TABS)}")
    tabs = run.tabs()
    if isinstance(active_tab, str):
        if active_tab not in tabs:
            raise ValueError(f"active_tab={active_tab!r}; this run's tabs: {', '.join(tabs)}")
        active_tab = tabs.index(active_tab)
    if not 0 <= active_tab < len(tabs):
        raise ValueError(f"active_tab={active_tab}; valid: 0..{len(tabs) - 1}")
    plots = _Plots(run)
    left = rrb.Vertical(
        follow_view(run), course_view(run, COURSE_ASPECT),
        plots.states("gait: wheel contact (truth)", c.GAIT),
        contact_schedule_view(plots), row_shares=list(LEFT_ROWS))
    right = rrb.Vertical(
        rrb.Tabs(*(TABS[t](run, plots) for t in tabs), active_tab=active_tab),
        rrb.Tabs(rrb.TextDocumentView(origin=f"/{c.MISSION_INFO}", name="mission"),
                 rrb.TextLogView(origin=f"/{c.MISSION_EVENTS}", name="events"),
                 active_tab=BOTTOM_TABS.index(bottom_tab)),
        row_shares=[3.2, 1])
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=list(COLUMNS)),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline=c.TIMELINE, state="collapsed"),
    )


def views(part: Any) -> list[Any]:
    """The views of a blueprint part, in layout order; in a ``Tabs`` only the active tab's
    (what is on screen)."""
    if hasattr(part, "class_identifier"):  # a view
        return [part]
    children = list(part.contents or [])
    if str(part.kind).endswith("Tabs") and children:
        children = [children[int(part.active_tab or 0)]]
    return [v for child in children for v in views(child)]
