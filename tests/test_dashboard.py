"""The Rerun dashboard: pure core -> .rrd that Rerun's own CLI reads, robot meshes and FK,
terrain shapes, and the node over real Zenoh on loopback. Never spawns a viewer."""

from __future__ import annotations

import contextlib
import json
import math
import re
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
import zenoh
from test_node_io import wait_for

from mission.dashboard import paths as c
from mission.dashboard.blueprint import (
    TAB_NAMES,
    RunLayout,
    commanded_path,
    dashboard_blueprint,
    layout_blueprint,
    views,
)
from mission.dashboard.core import DashboardConfig, DashboardCore
from mission.dashboard.recording import close_recording, open_recording
from mission.dashboard.robot_meshes import RobotPoser, load_robot_visual
from mission.dashboard.terrain import elements_from_mission, terrain_shapes
from mission.view import recording_path, viewer_command
from motion.plan import STATUSES, MpcPlan
from motion.plan_message import to_message
from robot_model import LEGS, wheel_link_name
from robot_model.robot import load_description, pin_model
from robot_model.so3 import quat_xyzw_from_rot_batch, rot_from_wxyz_batch
from rwlink.codec import encode
from rwlink.keys import key, truth_key
from rwlink.messages import (
    Control,
    Heartbeat,
    ImuSample,
    JointCommand,
    LocomotionState,
    MpcPlanMsg,
    SensorFrame,
    TruthState,
)
from rwlink.node_context import NodeContext
from rwlink.session import ZenohSettings, free_loopback_endpoint, open_session

pytestmark = pytest.mark.timeout(60)

TICK_S = 0.0025
MISSION = {
    "name": "dash-test", "mode": "lockstep", "seed": 3, "duration_s": 1.0, "actuators": "ideal",
    "plant": {"tick_s": TICK_S, "terrain": [
        {"type": "flat"},
        {"type": "step", "start_x_m": 2.0, "height_m": 0.1, "length_m": 1.0, "width_m": 2.0},
        {"type": "bumps", "start_x_m": 4.0, "length_m": 2.0, "height_m": 0.03,
         "spacing_m": 0.3, "width_m": 3.0},
    ]},
}
RERUN = [str(Path(sys.executable).with_name("rerun"))]
if not Path(RERUN[0]).is_file():
    RERUN = [sys.executable, "-m", "rerun"]


# -- reading recordings back with Rerun's own CLI -----------------------------------------
def rrd_chunks(path: Path) -> list[tuple[str, int, str]]:
    """(entity path, rows, data columns) of every chunk, from ``rerun rrd print``."""
    subprocess.run([*RERUN, "rrd", "verify", str(path)], check=True, capture_output=True,
                   timeout=30)
    out = subprocess.run([*RERUN, "rrd", "print", str(path)], check=True, capture_output=True,
                         text=True, timeout=30).stdout
    pat = re.compile(r"^Chunk\(\S+\) with (\d+) rows \([^)]*\) - (\S+) - data columns: \[(.*)\]")
    chunks = []
    for line in out.splitlines():
        m = pat.match(line.strip())
        if m:
            chunks.append((m.group(2), int(m.group(1)), m.group(3)))
    assert chunks, f"no chunks parsed from rerun rrd print:\n{out[:2000]}"
    return chunks


def entity_rows(chunks: list[tuple[str, int, str]]) -> dict[str, int]:
    """Rows per entity; static style chunks (series names, state colours) not counted."""
    rows: dict[str, int] = {}
    for path, n, cols in chunks:
        static_style = all(x.startswith(("SeriesLines:", "StateConfiguration:"))
                           for x in cols.split())
        rows[path] = rows.get(path, 0) + (0 if static_style else n)
    return rows


def series(path: Path, entity: str, column: str = "Scalars:scalars") -> tuple[np.ndarray, list]:
    """(sim_time [s], values) of one entity's temporal rows, read with ``rerun.chunk``."""
    from rerun.chunk import RrdReader

    ts: list[float] = []
    vs: list = []
    for ch in RrdReader(path).stream():
        if ch.entity_path != entity or ch.is_static or not ch.num_rows:
            continue
        rb = ch.to_record_batch()
        if column not in rb.schema.names:
            continue
        ts += (1e-9 * rb.column(c.TIMELINE).cast("int64").to_numpy()).tolist()  # ns
        vs += rb.column(column).to_pylist()
    order = np.argsort(ts, kind="stable")
    return np.asarray(ts)[order], [vs[i] for i in order]


# -- synthetic messages -------------------------------------------------------------------
def truth(k: int, contact: list[bool] | None = None) -> TruthState:
    d = load_description()
    t = k * TICK_S
    q = np.array(d.q_stand_joints)
    q[3::4] = 4.0 * t
    dq = np.zeros(16)
    dq[3::4] = 4.0
    yaw = 0.1 * t
    return TruthState(k, t, [0.4 * t, 0.0, d.stand_base_height_m],
                      [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)], [0.4, 0.0, 0.0],
                      [0.0, 0.0, 0.1], q.tolist(), dq.tolist(), np.sin(np.arange(16) + t).tolist(),
                      contact if contact is not None else [True, True, (k // 100) % 2 == 0, True])


EST_POS_ERR = np.array([0.03, 0.04, 0.0])  # |.| = 0.05 m
EST_VEL_ERR = np.array([0.0, 0.02, 0.0])   # |.| = 0.02 m/s
REF_FORWARD = 0.45


def mode_at(k: int) -> str:
    return "stand" if k < 100 else "wbc" if k < 300 else "fallback"


def est_contact(k: int) -> list[bool]:
    """The truth's pattern, except RF believed airborne for ticks 200..239."""
    return [True, not 200 <= k < 240, (k // 100) % 2 == 0, True]


def loco(k: int) -> LocomotionState:
    """The estimator's view of :func:`truth` (k): offset position and velocity, same attitude."""
    g = truth(k)
    yaw = 0.1 * g.sim_time_s
    contact = est_contact(k)
    force = np.array([[0.0, 0.0, 120.0] if cn else [0.0, 0.0, 0.0] for cn in contact])
    return LocomotionState(
        k, g.sim_time_s, (np.array(g.base_pos_m) + EST_POS_ERR).tolist(), g.base_quat_wxyz,
        (np.array(g.base_linvel_mps) + EST_VEL_ERR).tolist(), g.base_angvel_radps, contact,
        force.reshape(12).tolist(), [0.0, 0.0, 1.0], 0.5, 0.1,
        [REF_FORWARD * math.cos(yaw), REF_FORWARD * math.sin(yaw), 0.0], 0.1, mode_at(k),
        0 if k < 300 else 1, 0.7)


PLAN_N = 20        # intervals of a synthetic plan
PLAN_DT_S = 0.05
PLAN_FORCE_N = 100.0
PLAN_COM_OFFSET = np.array([0.0, 0.0, -0.09])


def plan_status_at(k: int) -> str:
    """Rejected solves for ticks 160..199; one max_iter (routine, not an event) at 40."""
    return "qp_failed" if 160 <= k < 200 else "max_iter" if k == 40 else "solved"


def plan_contact(tick: int) -> list[bool]:
    """A trot with overlaps, by tick (no rounding at phase boundaries): LF/RH, then RF/LH,
    period 160 ticks (0.4 s)."""
    ph = tick % 160
    return [ph < 96, ph >= 64, ph >= 64, ph < 96]


def plan_msg(k: int) -> MpcPlanMsg:
    """A plan made at tick k: the base from :func:`truth` (k) on at 0.4 m/s along x, the CoM
    9 cm below it, contacts by :func:`plan_contact` per node, 100 N up per contact."""
    g = truth(k)
    t0, n = g.sim_time_s, PLAN_N
    nodes = np.arange(n + 1)[:, None]
    base = np.asarray(g.base_pos_m) + 0.4 * PLAN_DT_S * nodes * np.array([1.0, 0.0, 0.0])
    w, x, y, z = g.base_quat_wxyz
    contact = np.array([plan_contact(k + round(j * PLAN_DT_S / TICK_S)) for j in range(n)])
    forces = np.zeros((n, 4, 3))
    forces[..., 2] = PLAN_FORCE_N * contact

    def zeros(width: int, nn: int) -> list[float]:
        return [0.0] * (width * nn)

    return MpcPlanMsg(
        due_tick=k + 8, source_tick=k, t0_s=t0, dt_s=PLAN_DT_S, n=n, status=plan_status_at(k),
        iterations=1 + k % 3, qp_iterations=12, x=zeros(24, n + 1), u=zeros(24, n),
        contact=contact.reshape(-1).tolist(), forces_W=forces.reshape(-1).tolist(),
        base_pos_W=base.reshape(-1).tolist(), base_quat_xyzw=[x, y, z, w] * (n + 1),
        base_linvel_W=zeros(3, n + 1), base_angvel_W=zeros(3, n + 1),
        com_pos_W=(base + PLAN_COM_OFFSET).reshape(-1).tolist(), joint_pos=zeros(16, n + 1),
        joint_vel=zeros(16, n), contact_vel_W=zeros(12, n), max_defect=1e-6,
        max_contact_vel=1e-3, solve_ms=10.0 + k % 7)


def sensors(k: int) -> SensorFrame:
    return SensorFrame(k, k * TICK_S, [0.0, 0.0, 9.81], [0.0, 0.0, 0.1], [0.1] * 16, [0.0] * 16,
                       [0.0] * 16)


def command(k: int) -> JointCommand:
    return JointCommand(k + 1, k, [0.1] * 16, [0.0] * 16, [0.5] * 16, [80.0] * 16, [2.0] * 16)


def drive_output(k: int) -> JointCommand:
    """The drives' 16-joint output; bus b's feed-forward torques are 0.2 + b."""
    return JointCommand(k, k - 1 if k else 0, [0.1] * 16, [0.0] * 16,
                        np.repeat(0.2 + np.arange(4), 4).tolist(), [300.0] * 16, [1.0] * 16)


@pytest.fixture(scope="module")
def visual():
    return load_robot_visual()


def make_core(rrd: Path, visual=None, config: DashboardConfig | None = None):
    rec, url = open_recording(rrd, "test-run", blueprint=dashboard_blueprint())
    assert url is None
    core = DashboardCore(rec, TICK_S, config or DashboardConfig(),
                         visual=visual, poser=RobotPoser(visual.bodies if visual else None),
                         terrain=elements_from_mission(MISSION))
    core.start(MISSION, "test-run")
    return rec, core


def feed(core: DashboardCore, events: list[tuple[Callable[[Any], None], Any]]) -> int:
    flushes = 0
    for handler, msg in events:
        handler(msg)
        if core.due():
            core.flush()
            flushes += 1
    core.flush()
    return flushes + 1


# -- core -> recording --------------------------------------------------------------------
def test_core_turns_a_message_stream_into_a_recording_rerun_reads(tmp_path, visual):
    rrd = tmp_path / "recording.rrd"
    rec, core = make_core(rrd, visual)
    n = 400  # 1 s of sim time
    events: list = []
    for k in range(n):
        events += [(core.on_truth, truth(k)), (core.on_sensors, sensors(k)),
                   (core.on_command, command(k)), (core.on_drive_output, drive_output(k))]
        if k % 20 == 0:
            events.append((core.on_heartbeat, Heartbeat("plant", "running" if k else "starting",
                                                        k // 20 + 1, k, k * TICK_S)))
    events.append((core.on_imu, ImuSample(n, n * TICK_S, [0.0, 0.0, 9.8], [0.0, 0.0, 0.0])))
    core.on_stats("plant", {"rate_hz": 400.0, "deadline_misses": 2,
                            "deadline_misses_by_producer": {"controller": 2}})
    flushes = feed(core, events)
    close_recording(rec)

    rows = entity_rows(rrd_chunks(rrd))
    expected = {
        "/world/robot/base", "/world/robot/LF_THIGH", *(f"/world/robot/{wheel_link_name(leg)}"
                                                         for leg in LEGS),
        "/world/terrain/0_flat", "/world/terrain/1_step", "/world/terrain/2_bumps",
        f"/{c.BASE_TRUTH}", f"/{c.CONTACTS}", f"/{c.WHEEL_DIRECTIONS}",
        "/ts/base/velocity/truth", "/ts/base/height/truth", "/ts/base/yaw_rate/truth",
        *(f"/ts/legs/{leg}/{s}" for leg in LEGS for s in ("q", "tau", "wheel_speed")),
        "/ts/imu/accel", "/ts/imu/gyro", "/ts/command/RH/q_des", "/ts/command/LF/kp",
        "/ts/drives/LF/tau_ff", "/ts/drives/LF/q_des", "/ts/drives/RH/kd",
        "/ts/nodes/rate_hz/plant", "/ts/nodes/deadline_misses_at_plant/controller",
        f"/{c.PATH_TRUTH}/done", f"/{c.PATH_TRUTH}/recent", f"/{c.BASE_FORWARD_TRUTH}",
        *(f"/gait/{leg}" for leg in LEGS), "/nodes/plant", f"/{c.MISSION_INFO}",
        f"/{c.MISSION_EVENTS}",
    }
    missing = expected - set(rows)
    assert not missing, f"entities missing from the recording: {sorted(missing)}"
    assert f"/{c.BASE_ESTIMATE}" not in rows  # reserved for the estimator, stays empty
    _, tau_ff = series(rrd, "/ts/drives/LH/tau_ff")  # each bus its own joints
    np.testing.assert_allclose(np.array(tau_ff), 2.2)
    # meshes in the body frames, logged once
    assert sum(1 for p in rows if p.startswith("/world/robot/base/")) > 5
    # full-rate series: every truth sample, batched (one chunk per flush, not per message)
    assert rows["/ts/legs/LF/q"] == n
    lf_q_chunks = [r for p, r, _ in rrd_chunks(rrd) if p == "/ts/legs/LF/q"]
    assert len(lf_q_chunks) <= flushes and max(lf_q_chunks) > 50
    # poses decimated to 50 Hz of sim time
    assert 45 <= rows["/world/robot/LF_WHEEL_L"] <= 55
    # the gait diagram holds transitions only (LH toggles every 100 ticks), not samples
    assert rows["/gait/LH"] == 4 and rows["/gait/LF"] == 1
    assert rows["/nodes/plant"] == 2  # starting -> running


def test_missing_topics_still_record(tmp_path):
    """Only ground truth (no sensors, commands, drives, heartbeats), no meshes."""
    rrd = tmp_path / "recording.rrd"
    rec, core = make_core(rrd, None, DashboardConfig(meshes=False))
    feed(core, [(core.on_truth, truth(k)) for k in range(200)])
    close_recording(rec)
    rows = entity_rows(rrd_chunks(rrd))
    assert {"/world/robot/base", "/world/robot/RH_WHEEL_L", "/world/base/truth", "/gait/RF",
            "/ts/base/velocity/truth", "/ts/legs/RH/tau"} <= set(rows)
    assert not any(p.startswith(("/ts/imu", "/ts/command", "/ts/drives", "/nodes/"))
                   for p in rows)
    assert not any(p.startswith("/world/robot/base/") for p in rows)  # meshes off
    # no LocomotionState (impedance controller): none of its paths, the truth lanes stay
    assert not set(LOCO_PATHS) & set(rows)
    assert not any(p.startswith(("/contacts/estimated", f"/{c.TS_LOCO}")) for p in rows)
    assert "/contacts/truth" in rows
    assert not any(p.startswith(PLAN_PREFIXES) for p in rows)  # no planner either


PLAN_PREFIXES = (f"/{c.PLAN}", f"/{c.TS_PLANNER}", f"/{c.CONTACT_SCHEDULE}/planned")
PLAN_PATHS = (f"/{c.PLAN_BASE}", f"/{c.PLAN_COM}", f"/{c.PLAN_FORCES}",
              *(f"/{c.TS_PLANNER}/{s}" for s in ("status_ok", "solve_ms", "iterations")),
              "/contacts/planned")
LOCO_PATHS = (
    f"/{c.BASE_ESTIMATE}", f"/{c.CONTACT_FORCES_EST}", f"/{c.TERRAIN_NORMAL_EST}",
    f"/{c.BASE_VELOCITY_CMD}", f"/{c.BASE_VELOCITY_REF}", f"/{c.BASE_VELOCITY_EST}",
    f"/{c.BASE_YAW_RATE_CMD}", f"/{c.BASE_YAW_RATE_REF}", f"/{c.BASE_YAW_RATE_EST}",
    "/ts/locomotion/estimator_error/position", "/ts/locomotion/estimator_error/velocity",
    "/ts/locomotion/solve_ms", "/ts/locomotion/qp_failures", "/ts/locomotion/mode",
    "/contacts/estimated",
)


def loco_run(core: DashboardCore, n: int = 400, truth_every: int = 1) -> int:
    """n ticks of truth (every ``truth_every``-th) and a LocomotionState every 4th tick;
    every other LocomotionState arrives before its tick's truth."""
    events: list = []
    for k in range(n):
        pair = []
        if k % truth_every == 0:
            pair.append((core.on_truth, truth(k)))
        if k % 4 == 0:
            pair.insert(0 if k % 8 == 4 else len(pair), (core.on_locomotion, loco(k)))
        events += pair
    return feed(core, events)


def test_locomotion_state_is_recorded(tmp_path, visual):
    rrd = tmp_path / "recording.rrd"
    rec, core = make_core(rrd, visual)
    loco_run(core)
    close_recording(rec)
    rows = entity_rows(rrd_chunks(rrd))
    missing = set(LOCO_PATHS) - set(rows)
    assert not missing, f"entities missing from the recording: {sorted(missing)}"
    assert "/contacts/truth" in rows
    assert "/ts/legs/LF/q" in rows and "/world/robot/base" in rows  # the old paths stay
    assert not any(p.startswith(PLAN_PREFIXES) for p in rows)  # a WBC run without a planner
    # series: every LocomotionState (scalar_hz 0); 3D at pose_hz (50 of 100 Hz)
    assert rows["/ts/locomotion/solve_ms"] == 100
    assert rows["/contacts/estimated"] == 100
    t_pose, _ = series(rrd, f"/{c.BASE_ESTIMATE}", "Transform3D:translation")
    assert 45 <= len(t_pose) <= 55
    assert rows[f"/{c.CONTACT_FORCES_EST}"] == len(t_pose)
    assert len(series(rrd, f"/{c.TERRAIN_NORMAL_EST}", "Arrows3D:vectors")[0]) == len(t_pose)

    # errors paired by tick, whichever of the two arrived first
    for name, want in (("position", np.linalg.norm(EST_POS_ERR)),
                       ("velocity", np.linalg.norm(EST_VEL_ERR))):
        t, v = series(rrd, f"/ts/locomotion/estimator_error/{name}")
        assert len(t) == 100
        np.testing.assert_allclose(np.array(v)[:, 0], want, atol=1e-9)
    # the reference, given in W, is projected on the estimated heading
    _, v = series(rrd, f"/{c.BASE_VELOCITY_REF}")
    np.testing.assert_allclose(np.array(v)[:, 0], REF_FORWARD, atol=1e-9)
    # truth velocity in W projected on the heading: 0.4 m/s forward, in both frames
    t, v = series(rrd, f"/{c.BASE_VELOCITY_EST}")
    yaw = 0.1 * t
    np.testing.assert_allclose(np.array(v)[:, 0], 0.4 * np.cos(yaw) + 0.02 * np.sin(yaw),
                               atol=1e-6)
    # controller mode as 0/1/2 at the right times
    t, v = series(rrd, "/ts/locomotion/mode")
    want = [c.MODE_CODE[mode_at(round(x / TICK_S))] for x in t]
    assert [x[0] for x in v] == want and set(want) == {0, 1, 2}
    # gait lanes: leg i at i + 0.8 * contact, estimate and truth each from its own source
    for i in range(len(LEGS)):
        t, v = series(rrd, "/contacts/estimated")
        want = [i + 0.8 * est_contact(round(x / TICK_S))[i] for x in t]
        np.testing.assert_allclose(np.array(v)[:, i], want, atol=1e-9)
        t, v = series(rrd, "/contacts/truth")
        want = [i + 0.8 * truth(round(x / TICK_S)).wheel_contact[i] for x in t]
        np.testing.assert_allclose(np.array(v)[:, i], want, atol=1e-9)
    # forces drawn from the nominal stance under the estimated base: on the ground
    # (the estimate stands at stand height, level), 0.24 m up for 120 N, 4 per sample
    t, origins = series(rrd, f"/{c.CONTACT_FORCES_EST}", "Arrows3D:origins")
    _, vectors = series(rrd, f"/{c.CONTACT_FORCES_EST}", "Arrows3D:vectors")
    for x, o, vec in zip(t, origins, vectors, strict=True):
        k = round(x / TICK_S)
        o, vec = np.array(o), np.array(vec)
        assert o.shape == (4, 3)
        np.testing.assert_allclose(o[:, 2], 0.0, atol=1e-6)
        centre = np.array(loco(k).est_pos_m)[:2]
        np.testing.assert_allclose(o[:, :2].mean(0), centre, atol=0.05)
        np.testing.assert_allclose(vec[:, 2], 0.24 * np.array(est_contact(k)), atol=1e-6)
        assert np.ptp(o[:, 0]) > 0.5 and np.ptp(o[:, 1]) > 0.3  # the stance's footprint
    # the normal (0.4 m) stands on the ground below the estimated base
    _, normals = series(rrd, f"/{c.TERRAIN_NORMAL_EST}", "Arrows3D:vectors")
    _, n_origins = series(rrd, f"/{c.TERRAIN_NORMAL_EST}", "Arrows3D:origins")
    np.testing.assert_allclose(np.array(normals)[:, 0],
                               np.tile([0.0, 0.0, 0.4], (len(normals), 1)), atol=1e-6)
    np.testing.assert_allclose(np.array(n_origins)[:, 0, 2], 0.0, atol=1e-6)
    # mode changes go to the event log
    text = [x if isinstance(x, str) else " ".join(x)
            for x in series(rrd, f"/{c.MISSION_EVENTS}", "TextLog:text")[1]]
    assert any("stand -> wbc" in x for x in text) and any("wbc -> fallback" in x for x in text)


def plan_run(core: DashboardCore, n: int = 400, quiet_after: int | None = None) -> int:
    """:func:`loco_run`'s stream plus a plan every 8th tick (50 Hz), each arriving after its
    source tick's state; no plans from tick ``quiet_after`` on (planner stopped)."""
    events: list = []
    for k in range(n):
        events.append((core.on_truth, truth(k)))
        if k % 4 == 0:
            events.append((core.on_locomotion, loco(k)))
        if k % 8 == 0 and (quiet_after is None or k < quiet_after):
            events.append((core.on_plan, plan_msg(k)))
    return feed(core, events)


def test_mpc_plans_are_recorded(tmp_path, visual):
    rrd = tmp_path / "recording.rrd"
    rec, core = make_core(rrd, visual)
    plan_run(core, n=640, quiet_after=400)  # plans for 1 s, then 0.6 s without
    close_recording(rec)
    rows = entity_rows(rrd_chunks(rrd))
    missing = set(PLAN_PATHS) - set(rows)
    assert not missing, f"entities missing from the recording: {sorted(missing)}"
    assert not set(LOCO_PATHS) - set(rows) and "/ts/legs/LF/q" in rows  # the rest stays
    ks = list(range(0, 400, 8))  # the 50 plans' source ticks

    # series: every plan (scalar_hz 0), stamped at t0
    t, v = series(rrd, f"/{c.TS_PLANNER}/status_ok")
    np.testing.assert_allclose(t, np.array(ks) * TICK_S, atol=1e-9)
    want = [float(plan_status_at(k) in ("solved", "max_iter")) for k in ks]
    assert [x[0] for x in v] == want and want.count(0.0) == 5  # ticks 160..192
    _, v = series(rrd, f"/{c.TS_PLANNER}/solve_ms")
    np.testing.assert_allclose(np.array(v)[:, 0], [10.0 + k % 7 for k in ks])
    _, v = series(rrd, f"/{c.TS_PLANNER}/iterations")
    np.testing.assert_allclose(np.array(v)[:, 0], [1 + k % 3 for k in ks])
    # planned contact lanes: the plan's first node, leg i at i + 0.8 * contact
    for i in range(len(LEGS)):
        t, v = series(rrd, "/contacts/planned")
        assert len(t) == 50
        np.testing.assert_allclose(np.array(v)[:, i],
                                   [i + 0.8 * plan_contact(round(x / TICK_S))[i] for x in t],
                                   atol=1e-9)
        assert len(set(np.array(v)[:, i])) == 2  # the lane switches

    # 3D: one plan every 0.2 s of sim time (plan_hz 5), each the whole horizon
    t3, strips = series(rrd, f"/{c.PLAN_BASE}", "LineStrips3D:strips")
    np.testing.assert_allclose(t3, [0.0, 0.2, 0.4, 0.6, 0.8], atol=1e-9)
    assert rows[f"/{c.PLAN_COM}"] == rows[f"/{c.PLAN_FORCES}"] == 5
    _, com = series(rrd, f"/{c.PLAN_COM}", "LineStrips3D:strips")
    _, colors = series(rrd, f"/{c.PLAN_BASE}", "LineStrips3D:colors")
    for x, strip, com_strip, col in zip(t3, strips, com, colors, strict=True):
        msg = plan_msg(round(x / TICK_S))
        base = np.array(msg.base_pos_W).reshape(PLAN_N + 1, 3)
        assert len(strip) == 1  # one strip per time
        np.testing.assert_allclose(np.array(strip[0]), base, atol=1e-5)  # float32
        np.testing.assert_allclose(np.array(com_strip[0]), base + PLAN_COM_OFFSET, atol=1e-5)
        # a rejected solve's fallback plan (t = 0.4: tick 160) is drawn red
        assert (col[0] == 0xDC1E1EFF) == (msg.status == "qp_failed"), (x, hex(col[0]))
    # forces of the first node, from the nominal stance under the planned base: on the
    # ground, 0.2 m (100 N at 2 mm/N) up for the legs planned in contact
    tf, origins = series(rrd, f"/{c.PLAN_FORCES}", "Arrows3D:origins")
    _, vectors = series(rrd, f"/{c.PLAN_FORCES}", "Arrows3D:vectors")
    np.testing.assert_allclose(tf, t3)
    for x, o, vec in zip(tf, origins, vectors, strict=True):
        o, vec = np.array(o), np.array(vec)
        assert o.shape == (4, 3)
        np.testing.assert_allclose(o[:, 2], 0.0, atol=1e-6)
        np.testing.assert_allclose(o[:, :2].mean(0), truth(round(x / TICK_S)).base_pos_m[:2],
                                   atol=0.05)
        np.testing.assert_allclose(vec[:, 2], 0.2 * np.array(plan_contact(round(x / TICK_S))),
                                   atol=1e-6)
        np.testing.assert_allclose(vec[:, :2], 0.0, atol=1e-9)

    # the planner stopped (last plan at tick 392): its drawing cleared plan_stale_s later
    tc, _ = series(rrd, f"/{c.PLAN}", "Clear:is_recursive")
    np.testing.assert_allclose(tc, [392 * TICK_S + core.cfg.plan_stale_s], atol=1e-9)
    # status changes go to the event log (solved <-> max_iter does not)
    text = [x if isinstance(x, str) else " ".join(x)
            for x in series(rrd, f"/{c.MISSION_EVENTS}", "TextLog:text")[1]]
    planner_events = [x for x in text if x.startswith("planner:")]
    assert len(planner_events) == 3, planner_events
    assert "first plan (solved)" in planner_events[0]
    assert "solved -> qp_failed" in planner_events[1]
    assert "qp_failed -> solved" in planner_events[2]


def test_a_solved_plan_is_drawn_as_planned(tmp_path, visual, solved_plan):
    """A real plan through its wire form: the strips are its trajectories, the arrows its
    first node's forces standing on the ground, the lanes its first node's contacts."""
    plan = solved_plan
    rrd = tmp_path / "recording.rrd"
    rec, core = make_core(rrd, visual)
    feed(core, [(core.on_truth, truth(0)), (core.on_plan, to_message(plan, 8, 0, 17.5)),
                *((core.on_truth, truth(k)) for k in range(1, 80))])
    close_recording(rec)
    _, base = series(rrd, f"/{c.PLAN_BASE}", "LineStrips3D:strips")
    _, com = series(rrd, f"/{c.PLAN_COM}", "LineStrips3D:strips")
    np.testing.assert_allclose(np.array(base[0][0]), plan.base_pos_W, atol=1e-5)
    np.testing.assert_allclose(np.array(com[0][0]), plan.com_pos_W, atol=1e-5)
    assert np.ptp(plan.base_pos_W[:, 0]) > 0.3  # the plan moves forward: a real strip
    _, origins = series(rrd, f"/{c.PLAN_FORCES}", "Arrows3D:origins")
    _, vectors = series(rrd, f"/{c.PLAN_FORCES}", "Arrows3D:vectors")
    np.testing.assert_allclose(np.array(vectors[0]), 0.002 * plan.forces_W[0], atol=1e-5)
    # the planned base stands at stand height, level: the stance's points on the ground
    np.testing.assert_allclose(np.array(origins[0])[:, 2], 0.0, atol=0.02)
    # the legs in contact carry the weight, the others none
    fz = plan.forces_W[0][:, 2]
    assert np.all(fz[plan.contact[0]] > 50.0) and np.allclose(fz[~plan.contact[0]], 0.0)
    _, v = series(rrd, "/contacts/planned")
    for i in range(len(LEGS)):
        assert v[0][i] == pytest.approx(i + 0.8 * plan.contact[0][i])
    _, v = series(rrd, f"/{c.TS_PLANNER}/solve_ms")
    assert v[0][0] == pytest.approx(17.5)


def test_plan_ok_statuses_match_the_planner():
    """The dashboard's status_ok agrees with MpcPlan.ok for every status the planner has."""
    for status in STATUSES:
        ok = MpcPlan.ok.fget(type("P", (), {"status": status})())
        assert (status in c.PLAN_OK_STATUSES) == ok, status


def test_plan_decimation_follows_plan_hz(tmp_path):
    """plan_hz 0: every plan drawn; no kinematics: strips, no force arrows."""
    rrd = tmp_path / "recording.rrd"
    rec, core = make_core(rrd, None, DashboardConfig(meshes=False, plan_hz=0.0))
    core.plan.stance_B = None
    plan_run(core, n=200)
    close_recording(rec)
    rows = entity_rows(rrd_chunks(rrd))
    assert rows[f"/{c.PLAN_BASE}"] == rows[f"/{c.TS_PLANNER}/solve_ms"] == 25
    assert f"/{c.PLAN_FORCES}" not in rows
    assert f"/{c.PLAN}" not in rows  # plans until the end: never cleared
    with pytest.raises(ValueError, match="plan_hz"):
        DashboardConfig(plan_hz=-1.0)


def test_estimator_error_with_truth_preview(tmp_path):
    """Truth at 50 Hz (every 8th tick), LocomotionState at 100 Hz: every other one pairs."""
    rrd = tmp_path / "recording.rrd"
    rec, core = make_core(rrd, None, DashboardConfig(meshes=False))
    loco_run(core, truth_every=8)
    close_recording(rec)
    t, v = series(rrd, "/ts/locomotion/estimator_error/position")
    assert len(t) == 50
    np.testing.assert_allclose(np.round(t / TICK_S) % 8, 0.0)
    np.testing.assert_allclose(np.array(v)[:, 0], 0.05, atol=1e-9)


def test_locomotion_state_without_truth(tmp_path):
    """No ground truth at all: the loop's own view is still drawn, no errors, nothing piles up."""
    rrd = tmp_path / "recording.rrd"
    rec, core = make_core(rrd, None, DashboardConfig(meshes=False))
    feed(core, [(core.on_locomotion, loco(k)) for k in range(0, 800, 4)])
    assert len(core.locomotion.err_pending) <= 2 * core.cfg.flush_s / (4 * TICK_S) + 1
    close_recording(rec)
    rows = entity_rows(rrd_chunks(rrd))
    assert {f"/{c.BASE_ESTIMATE}", "/ts/locomotion/mode", "/contacts/estimated"} <= set(rows)
    assert "/ts/locomotion/estimator_error/position" not in rows
    assert not any(p.startswith(("/contacts/truth", "/ts/base/velocity/truth")) for p in rows)


def test_dashboard_core_takes_the_default_feed(tmp_path, visual):
    """The default feed (truth/preview at 50 Hz, LocomotionState at 100 Hz, MPC plans at
    50 Hz, heartbeats; meshes and FK on) for 4 s of sim time: every message is taken.
    Its cost is measured by ``make bench`` (runs with and without the dashboard), not
    asserted here: timings on this machine are too noisy for a test."""
    rrd = tmp_path / "recording.rrd"
    rec, core = make_core(rrd, visual)
    events: list = []
    for k in range(4 * 400):
        if k % 8 == 0:
            events += [(core.on_truth, truth(k)), (core.on_plan, plan_msg(k))]
        if k % 4 == 0:
            events.append((core.on_locomotion, loco(k)))
        if k % 40 == 0:
            events.append((core.on_heartbeat, Heartbeat("plant", "running", k, k, k * TICK_S)))
    feed(core, events)
    close_recording(rec)
    assert core.counters.messages["locomotion"] == 4 * 100
    assert core.counters.messages["plan"] == 4 * 50


def test_empty_run_still_writes_a_valid_recording(tmp_path):
    rrd = tmp_path / "recording.rrd"
    rec, core = make_core(rrd, None, DashboardConfig(meshes=False))
    core.flush()
    close_recording(rec)
    rows = entity_rows(rrd_chunks(rrd))
    assert f"/{c.MISSION_INFO}" in rows and "/world/terrain/0_flat" in rows


def test_scalar_decimation(tmp_path):
    rrd = tmp_path / "recording.rrd"
    rec, core = make_core(rrd, None, DashboardConfig(meshes=False, scalar_hz=100.0))
    feed(core, [(core.on_truth, truth(k)) for k in range(400)])
    close_recording(rec)
    rows = entity_rows(rrd_chunks(rrd))
    assert 95 <= rows["/ts/base/height/truth"] <= 101


# -- robot meshes and FK ------------------------------------------------------------------
def test_robot_meshes_load_from_the_installed_description(visual):
    assert len(visual.meshes) > 10
    assert len(visual.bodies) == 17 and visual.bodies[0] == "base"
    for m in visual.meshes:
        assert m.body in visual.bodies
        assert m.vertices.ndim == 2 and m.vertices.shape[1] == 3 and len(m.vertices) >= 3
        assert np.all(np.isfinite(m.vertices))
        assert m.faces.max() < len(m.vertices)
        assert m.colors.shape == (len(m.vertices), 4)
        # every vertex within ~1 m of its body frame (a wrong unit or frame would not be)
        assert np.abs(m.vertices).max() < 1.0, m.name
    sources = {m.source for m in visual.meshes}
    assert {"base.dae", "thigh.dae", "drive.dae", "tyre"} <= sources
    for leg in LEGS:  # legs carry meshes on every moving body
        for body in (f"{leg}_HIP", f"{leg}_THIGH", f"{leg}_SHANK", wheel_link_name(leg)):
            assert visual.meshes_of(body), body


def test_fk_of_wheel_links_matches_pinocchio():
    poser = RobotPoser()
    model = pin_model()
    data = model.createData()
    rng = np.random.default_rng(7)
    for _ in range(5):
        pos = rng.uniform(-1, 1, 3)
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        qj = rng.uniform(-1, 1, 16)
        T, R = poser.poses(pos, quat, qj)
        q = pin.neutral(model)
        q[:3] = pos
        q[3:7] = [quat[1], quat[2], quat[3], quat[0]]
        q[7:] = qj
        pin.framesForwardKinematics(model, data, q)
        for leg in LEGS:
            b = poser.bodies.index(wheel_link_name(leg))
            M = data.oMf[model.getFrameId(wheel_link_name(leg), pin.BODY)]
            np.testing.assert_allclose(T[b], M.translation, atol=1e-9)
            np.testing.assert_allclose(R[b], M.rotation, atol=1e-9)
            qx = quat_xyzw_from_rot_batch(R[b])
            ref = pin.Quaternion(M.rotation).coeffs()
            assert min(np.abs(qx - ref).max(), np.abs(qx + ref).max()) < 1e-9


def test_quaternion_conversion_round_trips():
    rng = np.random.default_rng(1)
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    R = rot_from_wxyz_batch(q)
    back = quat_xyzw_from_rot_batch(R)  # x, y, z, w
    ref = q[:, [1, 2, 3, 0]] * np.sign(q[:, :1])
    np.testing.assert_allclose(back, ref, atol=1e-9)


# -- terrain ------------------------------------------------------------------------------
def test_terrain_shapes_from_the_mission():
    shapes = terrain_shapes(elements_from_mission(MISSION), plane_half_extent_m=10.0)
    assert [s.path for s in shapes] == ["world/terrain/0_flat", "world/terrain/1_step",
                                        "world/terrain/2_bumps"]
    flat, step, bumps = shapes
    assert flat.box_half_sizes[0][:2] == (10.0, 10.0)  # 200 m plane clamped
    assert flat.box_centers[0][2] < 0.0  # slab under the surface
    assert step.box_centers and max(c[2] + h[2] for c, h in zip(step.box_centers,
                                                                step.box_half_sizes,
                                                                strict=True)) == pytest.approx(0.1)
    assert len(bumps.cyl_centers) >= 5 and not bumps.box_centers


def test_view_helpers(tmp_path):
    with pytest.raises(FileNotFoundError):
        recording_path(tmp_path)
    (tmp_path / "recording.rrd").write_bytes(b"")
    assert recording_path(tmp_path) == tmp_path / "recording.rrd"
    cmd = viewer_command(tmp_path / "recording.rrd")
    assert cmd[-1].endswith("recording.rrd")


# -- the blueprint ------------------------------------------------------------------------
def _mission(name: str, **over: Any) -> dict[str, Any]:
    from mission.config import load_mission
    from rwlink.config import to_dict

    return {**to_dict(load_mission(name)), **over}


def test_each_run_gets_the_panels_it_can_fill():
    """No MPC panels without a planner, no drives or CAN tab with ideal actuators."""
    def names(mission):
        return {v.name for v in views(dashboard_blueprint(mission).root_container)}

    hybrid, course = _mission("hybrid_trot"), _mission("drive_course")
    assert RunLayout.of(hybrid).tabs() == TAB_NAMES
    assert {"MPC solve [ms]", "MPC plan ok, SQP iterations"} <= names(hybrid)
    assert not {"MPC solve [ms]", "MPC plan ok, SQP iterations"} & names(course)
    assert RunLayout.of(_mission("stand")).tabs() == TAB_NAMES  # impedance: the loop's state too
    ideal = RunLayout.of(_mission("hybrid_trot", actuators="ideal"))
    assert ideal.tabs() == ("locomotion", "base", "legs", "IMU", "nodes")
    # the legs tab plots the rule the plant applies: the drives' or the controller's
    def rule_paths(mission):
        bp = layout_blueprint(RunLayout.of(mission), "legs")
        return {r for v in views(bp.root_container) if v.name.endswith("q_des [rad]")
                for r in v.contents}
    assert all("/ts/drives/" in r or "/ts/legs/" in r for r in rule_paths(hybrid))
    assert any("/ts/command/" in r for r in rule_paths(_mission("hybrid_trot",
                                                                 actuators="ideal")))
    with pytest.raises(ValueError, match="drives"):
        layout_blueprint(ideal, "drives")
    with pytest.raises(ValueError, match="valid"):
        layout_blueprint(ideal, 9)
    assert layout_blueprint(ideal, "nodes").root_container.contents[1].contents[0] \
        .active_tab == 4


def test_commanded_path_and_course_box():
    """The course box holds the terrain's features and where the command drives to."""
    course = _mission("drive_course")
    run = RunLayout.of(course)
    # 1 m/s from 2 s to 22 s, ramps of 1 s: ~20 m along x, a slight curve to the left
    path = commanded_path(course["controller"]["command"], (0.0, 0.0, 0.0), 24.0)
    assert path[-1, 0] == pytest.approx(20.0, abs=0.6) and 0.0 < path[-1, 1] < 3.0
    assert run.course_lo_m[0] < -3.0 and run.course_hi_m[0] > path[-1, 0]  # the step at -3 m
    assert run.start_m[2] == pytest.approx(0.20 + 0.55)  # on the 0.2 m block
    # a circle: the yaw rate turns the path back
    circ = commanded_path({"keyframes": [{"t_s": 0.0, "forward_mps": 1.0, "yaw_rate_radps": 1.0},
                                         {"t_s": 10.0, "forward_mps": 1.0,
                                          "yaw_rate_radps": 1.0}]}, (0.0, 0.0, 0.0), 2 * math.pi)
    np.testing.assert_allclose(circ[-1], [0.0, 0.0], atol=0.15)
    assert circ[:, 1].max() == pytest.approx(2.0, abs=0.1)
    assert len(commanded_path({}, (1.0, 2.0, 0.0), 5.0)) == 1


def test_every_panel_selects_recorded_data(tmp_path, visual):
    """Every view of the full layout selects at least one entity that a run with every
    source (truth, locomotion state, plans, IMU, drives, heartbeats, stats, events) fills;
    selectors use no wildcard but the subtree suffix ``/**`` (an entity filter has no
    other)."""
    rrd = tmp_path / "recording.rrd"
    rec, core = make_core(rrd, visual)
    stats = {"rate_hz": 400.0, "deadline_misses": 0, "decode_errors": 0, "solve_ms_p50": 1.0,
             "solve_ms_p99": 2.0, "deadline_misses_by_producer": {"drives": 0},
             "can_bus": {"bus": "LF", "load_pct": 20.0, "errors": 0, "dropped": 0},
             "drives": {"LF_HAA": {"state": "OPERATIONAL", "errors": [], "temperature_c": 30.0}}}
    events: list = []
    for k in range(400):
        events.append((core.on_truth, truth(k)))
        if k % 4 == 0:
            events.append((core.on_locomotion, loco(k)))
        if k % 8 == 0:
            events += [(core.on_plan, plan_msg(k)), (core.on_drive_output, drive_output(k)),
                       (core.on_imu, ImuSample(k, k * TICK_S, [0.0, 0.0, 9.8], [0.0] * 3))]
        if k % 40 == 0:
            events.append((core.on_heartbeat, Heartbeat("plant", "running", k, k, k * TICK_S)))
        if k % 100 == 0:
            events.append((lambda s: core.on_stats("drives_LF", s), stats))
    feed(core, events)
    close_recording(rec)
    recorded = {p for p, n in entity_rows(rrd_chunks(rrd)).items() if n > 0}
    layout = RunLayout()
    for tab in layout.tabs():
        for view in views(layout_blueprint(layout, tab).root_container):
            contents = [view.contents] if isinstance(view.contents, str) else view.contents
            rules = [r if r[:1] in "+-" else f"+ {r}" for r in contents]
            rules = [r.replace("$origin", str(view.origin).rstrip("/")) for r in rules]
            assert all("*" not in r.replace("/**", "") for r in rules), (view.name, rules)
            selected = {p for p in recorded for r in rules if r.startswith("+ ")
                        and _matches(r[2:].strip(), p)}
            assert selected, f"{tab}: view {view.name!r} selects nothing: {rules}"


def _matches(rule: str, path: str) -> bool:
    if rule.endswith("/**"):
        root = rule[:-3]
        return path == root or path.startswith(root + "/")
    return path == rule


# -- the node over real Zenoh -------------------------------------------------------------
@contextlib.contextmanager
def hub_session() -> Iterator[tuple[zenoh.Session, ZenohSettings]]:
    endpoint = free_loopback_endpoint()
    hub = open_session(ZenohSettings(listen=(endpoint,)))
    try:
        yield hub, ZenohSettings(connect=(endpoint,))
    finally:
        hub.close()




def test_node_records_a_run_over_zenoh_and_stops_on_control(tmp_path):
    from mission.dashboard.node import run
    from rwlink.codec import Codec

    run_id = "dashtest"
    with hub_session() as (hub, child):
        states: list[str] = []
        hb_codec = Codec(Heartbeat)

        def on_hb(sample: zenoh.Sample) -> None:
            states.append(hb_codec.decode(sample.payload.to_bytes()).state)

        sub = hub.declare_subscriber(key(run_id, "operator", "dashboard", "heartbeat"), on_hb)
        ctx = NodeContext(run_id=run_id, run_dir=str(tmp_path), node="dashboard",
                          host="operator", mode="lockstep", tick_s=TICK_S, duration_s=1.0,
                          seed=0, zenoh=child, mission=MISSION,
                          params={"meshes": False, "stats_period_s": 0.2, "viewer": "none"})
        errors: list[BaseException] = []

        def target() -> None:
            try:
                run(ctx)
            except BaseException as e:  # surfaced by the assertion below
                errors.append(e)

        th = threading.Thread(target=target, name="dashboard-under-test")
        th.start()
        try:
            wait_for(lambda: "running" in states, 15.0, what="the dashboard to run")
            # the default feed: the plant's 50 Hz previews (truth, IMU, applied command)
            pub_truth = hub.declare_publisher(truth_key(run_id, "preview"))
            pub_imu = hub.declare_publisher(key(run_id, "world", "plant", "imu_preview"))
            pub_cmd = hub.declare_publisher(key(run_id, "world", "plant", "command_preview"))
            pub_full = hub.declare_publisher(truth_key(run_id, "state"))  # not listened to
            pub_hb = hub.declare_publisher(key(run_id, "world", "plant", "heartbeat"))
            pub_loco = hub.declare_publisher(key(run_id, "lpc", "controller", "state"))
            pub_plan = hub.declare_publisher(key(run_id, "lpc", "planner", "plan"))
            time.sleep(0.2)  # let the subscriptions meet
            for k in range(240):
                pub_full.put(encode(truth(k)))
                if k % 8 == 0:
                    pub_truth.put(encode(truth(k)))
                    pub_imu.put(encode(ImuSample(k, k * TICK_S, [0.0, 0.0, 9.8], [0.0] * 3)))
                    pub_cmd.put(encode(command(k)))
                if k % 4 == 0:
                    pub_loco.put(encode(loco(k)))
                if k % 8 == 0:
                    pub_plan.put(encode(plan_msg(k)))
                if k % 40 == 0:
                    pub_hb.put(encode(Heartbeat("plant", "running", k // 40 + 1, k, k * TICK_S)))
                time.sleep(0.002)
            pub_truth.put(b"\x93not a TruthState")  # malformed: counted, not logged

            def dash_stats() -> dict | None:
                for reply in hub.get(key(run_id, "operator", "dashboard", "stats"), timeout=1.0):
                    if reply.ok is not None:
                        return json.loads(reply.ok.payload.to_bytes())
                return None

            def arrived(s: dict) -> bool:
                by = s["messages_by_kind"]
                return s["decode_errors"] >= 1 and all(
                    by.get(kind, 0) >= n for kind, n in (("truth", 30), ("imu", 30),
                                                         ("command", 30), ("plan", 30),
                                                         ("locomotion", 60)))

            stats = wait_for(lambda: (s := dash_stats()) and arrived(s) and s, 10.0,
                             what="the messages to arrive")
            assert stats["deadline_misses"] == 0
            assert {"rate_hz", "solve_ms_p50", "solve_ms_p99", "decode_errors"} <= set(stats)
            hub.put(key(run_id, "operator", "mission", "control"),
                    encode(Control("stop", "test over")))
            th.join(timeout=10.0)
            assert not th.is_alive(), "the dashboard did not stop on Control(stop)"
        finally:
            if th.is_alive():
                from rwlink.session import request_stop_all

                request_stop_all("test cleanup")
                th.join(timeout=10.0)
            sub.undeclare()
        assert not errors, errors
    rrd = tmp_path / "recording.rrd"
    assert rrd.is_file()
    rows = entity_rows(rrd_chunks(rrd))
    assert rows["/ts/legs/LF/q"] == 30  # the preview: every 8th tick
    assert rows["/ts/imu/accel"] == 30 and rows["/ts/command/RH/kp"] == 30  # ideal actuators
    assert not any(p.startswith("/ts/drives") for p in rows)
    assert {"/world/robot/base", "/ts/imu/accel", "/nodes/plant", "/gait/LH",
            "/ts/nodes/rate_hz/dashboard", f"/{c.MISSION_EVENTS}",
            "/ts/locomotion/estimator_error/position", "/contacts/estimated",
            f"/{c.BASE_VELOCITY_REF}"} <= set(rows)
    assert rows["/ts/locomotion/solve_ms"] == 60
    assert rows[f"/{c.TS_PLANNER}/solve_ms"] == 30 and rows["/contacts/planned"] == 30
    assert rows[f"/{c.PLAN_BASE}"] == 3  # t0 = 0, 0.2, 0.4 (plans until 0.58 s)


def test_stats_feed_can_load_and_drive_health(tmp_path: Path) -> None:
    rrd = tmp_path / "recording.rrd"
    rec, core = make_core(rrd, None, DashboardConfig(meshes=False))
    stats = {
        "rate_hz": 400.0, "decode_errors": 0,
        "can_bus": {"bus": "LF", "load_pct": 24.1, "frames": 100, "errors": 2, "dropped": 0},
        "drives": {"LF_HAA": {"state": "OPERATIONAL", "errors": [], "temperature_c": 31.0},
                   "LF_WHEEL": {"state": "FAULT", "errors": ["COMMAND_TIMEOUT"],
                                "temperature_c": 30.0}},
        "also": {"drive_master": {"rate_hz": 400.0, "solve_ms_p99": 1.5}},
    }
    core.on_stats("drives_LF", stats, t=0.5)
    core.on_stats("drives_LF", {**stats, "drives": {"LF_HAA": {"state": "???"}}}, t=1.0)
    core.flush()
    close_recording(rec)
    rows = {p.lstrip("/"): n for p, n in entity_rows(rrd_chunks(rrd)).items()}
    assert rows["ts/can/load_pct/LF"] == 2
    # the bus's drives in three numbers: worst state, active errors, hottest winding
    for stat, want in (("state", -1.0), ("errors", 1.0), ("temperature_c", 31.0)):
        t, v = series(rrd, f"/ts/drive_health/{stat}/LF")
        assert len(t) == 1 and v[0][0] == want, stat  # an unknown state is not plotted
    assert rows["ts/nodes/solve_ms_p99/drive_master"] == 2  # from "also", both times
    assert not any(k.startswith("ts/drive_health") and not k.endswith("/LF") for k in rows)
