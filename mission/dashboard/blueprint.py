"""The dashboard's layout, sent with every recording (``default_blueprint``).

Left: the 3D scene (robot, terrain, contacts, rolling directions; the estimator's base,
contact forces and terrain normal; the MPC plan's base and CoM trajectories and contact
forces), under it the gait diagram (per-leg stance/swing lanes, truth) and the contact
schedule (estimated vs planned vs true contact per leg). Right: tabs of time
series (locomotion, open by default; base, legs, IMU, drives, nodes) and, under them, the
mission panel and its event log. Views of the locomotion state stay empty in runs without
it (impedance controller), those of the plan in runs without a planner; their truth lines
still show.
"""

from __future__ import annotations

import rerun.blueprint as rrb

from . import paths as c


def _ts(name: str, *paths: str) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(name=name, origin="/", contents=[f"+ /{p}" for p in paths],
                              plot_legend=rrb.PlotLegend(visible=True))


def locomotion_tab() -> rrb.Container:
    """The locomotion loop (LocomotionState) against ground truth."""
    return rrb.Grid(
        _ts("forward speed [m/s]: command vs reference vs truth (vx)", c.BASE_VELOCITY_CMD,
            c.BASE_VELOCITY_REF, f"{c.TS_BASE}/velocity/truth"),
        _ts("yaw rate [rad/s]: command vs reference vs truth", c.BASE_YAW_RATE_CMD,
            c.BASE_YAW_RATE_REF, f"{c.TS_BASE}/yaw_rate/truth"),
        _ts("estimator error (same tick): position [m], velocity [m/s]",
            f"{c.TS_LOCO}/estimator_error/position", f"{c.TS_LOCO}/estimator_error/velocity"),
        _ts("velocity (heading frame) [m/s]: estimate vs truth", c.BASE_VELOCITY_EST,
            f"{c.TS_BASE}/velocity/truth"),
        _ts("WBC solve time [ms]", f"{c.TS_LOCO}/solve_ms"),
        _ts("controller mode (0 stand, 1 wbc, 2 fallback) and QP failures",
            f"{c.TS_LOCO}/mode", f"{c.TS_LOCO}/qp_failures"),
        _ts("MPC planner: solve time [ms], SQP iterations, plan ok (1) / rejected (0)",
            f"{c.TS_PLANNER}/solve_ms", f"{c.TS_PLANNER}/iterations",
            f"{c.TS_PLANNER}/status_ok"),
        name="locomotion", grid_columns=2)


def contact_schedule_view() -> rrb.TimeSeriesView:
    """Per leg i a lane i .. i + 0.8: estimated contact (thin), contact planned for the
    plan's first node (medium) and true contact (wide)."""
    return rrb.TimeSeriesView(
        name="contact schedule: estimated (blue), planned (orange), truth (grey); "
             "LF 0, RF 1, LH 2, RH 3",
        origin=f"/{c.CONTACT_SCHEDULE}",
        contents=[f"+ $origin/{src}/*" for src in ("truth", "estimated", "planned")],
        axis_y=rrb.ScalarAxis(range=(-0.2, len(c.LEGS)), zoom_lock=True),
        plot_legend=rrb.PlotLegend(visible=False))


def base_tab() -> rrb.Container:
    return rrb.Grid(
        _ts("base velocity (heading frame) [m/s]: truth vs command, reference, estimate",
            f"{c.TS_BASE}/velocity/truth", c.BASE_VELOCITY_CMD, c.BASE_VELOCITY_REF,
            c.BASE_VELOCITY_EST),
        _ts("yaw rate [rad/s]: truth vs command, reference, estimate",
            f"{c.TS_BASE}/yaw_rate/truth", c.BASE_YAW_RATE_CMD, c.BASE_YAW_RATE_REF,
            c.BASE_YAW_RATE_EST),
        _ts("base height above terrain [m]: truth vs command", f"{c.TS_BASE}/height/truth",
            c.BASE_HEIGHT_CMD),
        _ts("attitude [deg]", f"{c.TS_BASE}/attitude"),
        _ts("position [m]", f"{c.TS_BASE}/position"),
        _ts("angular velocity (base frame) [rad/s]", f"{c.TS_BASE}/angular_velocity"),
        name="base", grid_columns=2)


def legs_tab() -> rrb.Container:
    views = []
    for leg in c.LEGS:
        views += [
            _ts(f"{leg} joints [rad]: q (truth) vs q_des", f"{c.TS_LEGS}/{leg}/q",
                f"{c.TS_COMMAND}/{leg}/q_des", f"{c.TS_DRIVES}/{leg}/q_des"),
            _ts(f"{leg} torque [N m] (truth)", f"{c.TS_LEGS}/{leg}/tau"),
            _ts(f"{leg} wheel speed [rad/s] vs desired", f"{c.TS_LEGS}/{leg}/wheel_speed",
                f"{c.TS_COMMAND}/{leg}/wheel_speed_des", f"{c.TS_DRIVES}/{leg}/wheel_speed_des"),
        ]
    return rrb.Grid(*views, name="legs", grid_columns=3)


def imu_tab() -> rrb.Container:
    return rrb.Vertical(_ts("IMU specific force [m/s^2]", f"{c.TS_IMU}/accel"),
                        _ts("IMU angular rate [rad/s]", f"{c.TS_IMU}/gyro"), name="IMU")


def drives_tab() -> rrb.Container:
    views = []
    for bus in c.LEGS:
        views += [
            _ts(f"{bus} feed-forward torque [N m]", f"{c.TS_DRIVES}/{bus}/tau_ff",
                f"{c.TS_COMMAND}/{bus}/tau_ff"),
            _ts(f"{bus} stiffness kp [N m/rad]", f"{c.TS_DRIVES}/{bus}/kp",
                f"{c.TS_COMMAND}/{bus}/kp"),
            _ts(f"{bus} damping kd [N m s/rad]", f"{c.TS_DRIVES}/{bus}/kd",
                f"{c.TS_COMMAND}/{bus}/kd"),
        ]
    return rrb.Grid(*views, name="drives", grid_columns=3)


def nodes_tab() -> rrb.Container:
    return rrb.Vertical(
        rrb.StateTimelineView(origin=f"/{c.NODES}", name="node states (heartbeats)"),
        rrb.Grid(
            rrb.TimeSeriesView(name="rate [Hz]", origin=f"/{c.TS_NODES}",
                               contents=["+ $origin/*/rate_hz"]),
            rrb.TimeSeriesView(name="deadline misses", origin=f"/{c.TS_NODES}",
                               contents=["+ $origin/*/deadline_misses",
                                         "+ $origin/*/deadline_misses_at_plant"]),
            rrb.TimeSeriesView(name="decode errors", origin=f"/{c.TS_NODES}",
                               contents=["+ $origin/*/decode_errors"]),
            rrb.TimeSeriesView(name="solve time p50/p99 [ms]", origin=f"/{c.TS_NODES}",
                               contents=["+ $origin/*/solve_ms_p50", "+ $origin/*/solve_ms_p99"]),
            grid_columns=2),
        row_shares=[1, 2], name="nodes")


def can_tab() -> rrb.Container:
    """Bus load and drive health, from the drive emulators' stats (queried every 2 s)."""
    return rrb.Grid(
        rrb.TimeSeriesView(name="CAN bus load [%]", origin=f"/{c.TS_CAN}",
                           contents=["+ $origin/*/load_pct"]),
        rrb.TimeSeriesView(name="CAN malformed frames / late commands", origin=f"/{c.TS_CAN}",
                           contents=["+ $origin/*/errors", "+ $origin/*/dropped"]),
        rrb.TimeSeriesView(name="drive state (2 operational, -1 fault)",
                           origin=f"/{c.TS_HEALTH}", contents=["+ $origin/*/state"]),
        rrb.TimeSeriesView(name="drive errors / winding temperature [degC]",
                           origin=f"/{c.TS_HEALTH}",
                           contents=["+ $origin/*/errors", "+ $origin/*/temperature_c"]),
        grid_columns=2, name="CAN + drives")


def scene_view() -> rrb.Spatial3DView:
    """Everything under ``world``: robot, terrain, the estimate and the MPC plan."""
    return rrb.Spatial3DView(
        name="3D", origin=f"/{c.WORLD}",
        contents=["+ $origin/**"],  # includes world/plan (base, com, forces)
    )


def dashboard_blueprint() -> rrb.Blueprint:
    """The full layout; every path it names may stay empty (missing topics)."""
    left = rrb.Vertical(
        scene_view(),
        rrb.StateTimelineView(origin=f"/{c.GAIT}", name="gait: wheel contact (truth)"),
        contact_schedule_view(),
        row_shares=[3, 0.8, 1.2])
    right = rrb.Vertical(
        rrb.Tabs(locomotion_tab(), base_tab(), legs_tab(), imu_tab(), drives_tab(), can_tab(), nodes_tab(),
                 active_tab=0),
        rrb.Tabs(rrb.TextDocumentView(origin=f"/{c.MISSION_INFO}", name="mission"),
                 rrb.TextLogView(origin=f"/{c.MISSION_EVENTS}", name="events")),
        row_shares=[3, 1])
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=[1.1, 1.0]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline=c.TIMELINE, state="expanded"),
    )
