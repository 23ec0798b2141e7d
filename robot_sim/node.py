"""Process shell of the plant: owns simulated time and runs the clock.

Each tick k: take the outputs due at k (lockstep: wait for them, re-sending
the input they are computed from while waiting; realtime: count a deadline
miss and keep the last value), step the physics, publish sensors and ground
truth of tick k+1, and in realtime sleep to the wall clock.

Whatever scores the run against the truth tick by tick (the mission's evaluation) is
handed in as a :class:`TruthObserver` by whoever composes the world process
(``mission.evaluation.run_plant``): the plant feeds it and reports its summary, and
never imports it.
"""

from __future__ import annotations

import collections
import logging
import time
from pathlib import Path
from typing import Any, Protocol

import mujoco
import numpy as np

from robot_sim.config import PlantConfig
from robot_sim.metrics import TruthMetrics
from robot_sim.plant import JointTargets, Plant, Truth
from robot_sim.step_crossing import StepCrossings
from rwlink.clock import DueGate
from rwlink.config import from_dict
from rwlink.errors import SimulationError
from rwlink.keys import key, truth_key
from rwlink.messages import (
    SCHEMA_BY_NAME,
    ImuSample,
    JointCommand,
    JointState,
    SensorFrame,
    TruthState,
)
from rwlink.node_context import NodeContext, Participant
from rwlink.participant import solve_ms_percentiles
from rwlink.session import NodeIO

log = logging.getLogger(__name__)
#: ``truth/preview`` carries every 8th truth sample (50 Hz): enough for a dashboard, and
#: each 400 Hz subscriber would cost the plant a delivery per tick. ``imu_preview`` and
#: ``command_preview`` (the joint rule the plant applies: the drives' output through CAN,
#: the controller's command with ideal actuators) are decimated the same way.
PREVIEW_EVERY_TICKS = 8
RESEND_AFTER_S = 0.1  # lockstep: re-publish an input whose output is this late


def _targets(cmd: JointCommand) -> JointTargets:
    return JointTargets(np.asarray(cmd.q_des_rad), np.asarray(cmd.dq_des_radps),
                        np.asarray(cmd.tau_ff_nm), np.asarray(cmd.kp_nm_per_rad),
                        np.asarray(cmd.kd_nms_per_rad))


class TruthObserver(Protocol):
    """Something that watches the ground truth tick by tick beside the plant (never fed
    back into it): it subscribes to what it needs once, sees every tick's truth, and its
    summary goes into the plant's statistics under its ``name``."""

    name: str

    def attach(self, io: NodeIO, run_id: str) -> None: ...

    def observe(self, tick: int, truth: Truth, com_W: np.ndarray) -> None:
        """``truth`` of ``tick`` and the realized whole-body CoM (3,) [m] in W."""

    def summary(self) -> dict[str, Any]: ...


class PlantNode:
    def __init__(self, ctx: NodeContext, io: NodeIO) -> None:
        self.ctx, self.io = ctx, io
        self.cfg = from_dict(PlantConfig, ctx.mission.get("plant"), "$.plant")
        self.plant = Plant(self.cfg, ctx.rng(0), dump_dir=Path(ctx.run_dir))
        self.metrics = TruthMetrics(self.plant.desc.total_mass_kg, self.cfg.tick_s)
        self.crossings = StepCrossings.for_terrain(
            self.cfg.terrain, self.cfg.start.x_m, self.plant.desc.wheel.radius_m, self.cfg.tick_s)
        self.observers: list[TruthObserver] = []
        self._root_body = mujoco.mj_name2id(self.plant.model, mujoco.mjtObj.mjOBJ_BODY, "base")
        self.targets = JointTargets.zero()
        self.gates: dict[Participant, DueGate[Any]] = {}
        self.misses: dict[str, int] = collections.Counter()
        self.overruns = 0  # realtime: ticks that started more than a tick late
        # Inputs by tick, kept for re-sending while a late output is awaited.
        self.history: collections.OrderedDict[int, tuple[Any, ...]] = collections.OrderedDict()
        # With emulated drives the plant sends the drives the joints' physical state and the
        # IMU goes to the LPC; with ideal actuators the controller gets a SensorFrame.
        self.emulated = ctx.mission.get("actuators") == "emulated"
        self.step_ms: list[float] = []
        self.loop_wall_s: float | None = None
        self.state, self.detail = "starting", ""
        for p in ctx.participants:
            gate: DueGate[Any] = DueGate()
            self.gates[p] = gate
            io.subscribe(key(ctx.run_id, p.host, p.node, p.topic), SCHEMA_BY_NAME[p.schema],
                         lambda m, g=gate: g.put(m.due_tick, m))
        if self.emulated:
            self.pub_imu, self.pub_js = io.publisher("imu"), io.publisher("joint_state")
            # The joint state first: the drives' STATE frames, which the LPC waits for
            # along with the IMU sample, start from it.
            self.pub_inputs = lambda msgs: (self.pub_js(msgs[1]), self.pub_imu(msgs[0]))
        else:
            pub_sensors = io.publisher("sensors")
            self.pub_inputs = lambda msgs: pub_sensors(msgs[0])
        self.pub_truth = io.publisher(truth_key(ctx.run_id, "state"))
        self.pub_preview = io.publisher(truth_key(ctx.run_id, "preview"))
        self.pub_imu_preview = io.publisher("imu_preview")
        self.pub_command_preview = io.publisher("command_preview")
        self.command: JointCommand | None = None  # the one applied this tick
        io.serve_stats(self.stats)

    def add_observer(self, observer: TruthObserver) -> None:
        """Feed ``observer`` every tick's truth from now on (before :meth:`run`)."""
        observer.attach(self.io, self.ctx.run_id)
        self.observers.append(observer)

    # -- publishing ------------------------------------------------------------
    def _publish(self) -> None:
        p, k = self.plant, self.plant.tick
        if self.emulated:
            # The drives' joint state goes out first, before the sensors and the truth are
            # computed: the plant <-> drives round trip is what a lockstep tick waits on.
            q, dq = p.joint_state()
            js = JointState(k, p.sim_time_s, q.tolist(), dq.tolist())
            self.pub_js(js)
            s, t = p.sense(), p.truth()
            msgs: tuple[Any, ...] = (
                ImuSample(k, p.sim_time_s, s.imu_accel_mps2.tolist(), s.imu_gyro_radps.tolist()),
                js)
            self.pub_imu(msgs[0])
        else:
            s, t = p.sense(), p.truth()
            msgs = (SensorFrame(k, p.sim_time_s, s.imu_accel_mps2.tolist(),
                                s.imu_gyro_radps.tolist(), s.joint_pos_rad.tolist(),
                                s.joint_vel_radps.tolist(), s.joint_tau_nm.tolist()),)
            self.pub_inputs(msgs)
        self.history[k] = msgs
        while len(self.history) > 256:
            self.history.popitem(last=False)
        truth = TruthState(
            k, p.sim_time_s, t.base_pos_m.tolist(), t.base_quat_wxyz.tolist(),
            t.base_linvel_mps.tolist(), t.base_angvel_radps.tolist(), t.joint_pos_rad.tolist(),
            t.joint_vel_radps.tolist(), t.joint_tau_nm.tolist(), t.wheel_contact.tolist())
        self.pub_truth(truth)
        if k % PREVIEW_EVERY_TICKS == 0:
            self.pub_preview(truth)
            self.pub_imu_preview(msgs[0] if self.emulated else ImuSample(
                k, p.sim_time_s, s.imu_accel_mps2.tolist(), s.imu_gyro_radps.tolist()))
            if self.command is not None:
                self.pub_command_preview(self.command)
        for o in self.observers:
            o.observe(k, t, p.data.subtree_com[self._root_body])
        if self.crossings.active:
            self.crossings.update(p.sim_time_s, t.base_pos_m, t.base_linvel_mps,
                                  p.wheel_centres_m())
        if k > 0:
            self.metrics.update(k, t.base_pos_m, t.base_quat_wxyz, t.base_linvel_mps,
                                t.joint_tau_nm, t.joint_vel_radps,
                                p.start_height_m + p.ground_height_m(*t.base_pos_m[:2]),
                                p.fall_cause(t))

    # -- the clock ---------------------------------------------------------------
    def _wait_participants_alive(self) -> bool:
        """Wait for the clock's participants and every other node of the launch.

        A node that misses tick 0 (e.g. the locomotion loop with emulated drives) stalls
        the chain, so the clock waits for all; optional nodes (the dashboard) are waited
        for at most ``optional_timeout_s``, so that one failing at start-up cannot hold
        the run forever.
        """
        io, run = self.io, self.ctx.run_id
        nodes = {f"{p.host}/{p.node}" for p in self.ctx.participants}
        nodes |= set(self.ctx.params.get("await_nodes", []))
        want = {f"rw/{run}/{n}/alive" for n in nodes}
        optional = {f"rw/{run}/{n}/alive" for n in self.ctx.params.get("await_optional", [])}
        t_end = time.monotonic() + float(self.ctx.params.get("optional_timeout_s", 30.0))
        while not io.stop_requested.is_set():
            io.heartbeat("starting", -1, 0.0, "waiting for the other nodes")
            have = set()
            for reply in io.session.liveliness().get(f"rw/{run}/*/*/alive", timeout=0.2):
                if reply.ok is not None:
                    have.add(str(reply.ok.key_expr))
            if want <= have:
                if optional <= have:
                    return True
                if time.monotonic() > t_end:
                    log.warning("starting without %s", ", ".join(sorted(optional - have)))
                    return True
            time.sleep(0.05)
        return False

    def _await_due(self, p: Participant, gate: DueGate[Any], k: int, src: int) -> bool:
        """Lockstep: block until p's output due at k is there (False: stop requested)."""
        io = self.io
        last_send = time.monotonic()
        while not gate.wait(k, 0.02):
            if io.stop_requested.is_set():
                return False
            io.heartbeat("waiting", k, self.plant.sim_time_s, f"{p.node} due {k}")
            if time.monotonic() - last_send > RESEND_AFTER_S and src in self.history:
                self.pub_inputs(self.history[src])
                last_send = time.monotonic()
        return True

    def run(self) -> None:
        ctx, io, plant = self.ctx, self.io, self.plant
        n_ticks = int(round(ctx.duration_s / self.cfg.tick_s))
        if not self._wait_participants_alive():
            return
        self.state = "running"
        self._publish()
        t0 = time.monotonic()
        period = self.cfg.tick_s / float(ctx.mission.get("rtf_target", 1.0))
        for k in range(n_ticks):
            for p, gate in self.gates.items():
                src = p.schedule.source_of_due(k)
                if src is None:
                    continue
                if ctx.mode == "lockstep":
                    if not self._await_due(p, gate, k, src):
                        self.state, self.detail = "stopping", "stop requested"
                        return
                elif not gate.has(k):
                    self.misses[p.node] += 1
            for p, gate in self.gates.items():
                out = gate.take_latest(k)
                if out is None:
                    continue
                if p.role == "command":
                    self.targets = _targets(out)
                    self.command = out
            ts = time.perf_counter()
            try:
                plant.step(self.targets)
            except SimulationError as e:
                self.state, self.detail = "failed", str(e)
                self.loop_wall_s = time.monotonic() - t0
                return
            self.step_ms.append((time.perf_counter() - ts) * 1e3)
            self._publish()
            if ctx.mode == "realtime":
                delay = t0 + (k + 1) * period - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                elif delay < -period:
                    self.overruns += 1
            io.heartbeat("running", plant.tick, plant.sim_time_s)
        self.loop_wall_s = time.monotonic() - t0
        self.state = "done"

    def stats(self) -> dict[str, Any]:
        return {
            "rate_hz": 1.0 / self.cfg.tick_s if self.plant.tick else None,
            "deadline_misses": self.overruns,
            **solve_ms_percentiles(self.step_ms),
            "decode_errors": self.io.counters.decode_errors,
            "ticks": self.plant.tick,
            "sim_time_s": self.plant.sim_time_s,
            "loop_wall_time_s": self.loop_wall_s,
            "state": self.state, "detail": self.detail,
            "nan_dump": str(self.plant.guard.dump_path) if self.plant.guard.dump_path else None,
            "deadline_misses_by_producer": {p.node: self.misses.get(p.node, 0)
                                            for p in self.gates},
            "plant_metrics": {**self.metrics.summary(), "sim_time_s": self.plant.sim_time_s},
            **{o.name: o.summary() for o in self.observers},
            "step_crossings": self.crossings.summary(),
        }


def run(ctx: NodeContext, observers: tuple[TruthObserver, ...] = ()) -> None:
    """The plant node; ``observers`` see the truth every tick (e.g. the mission's
    evaluation, ``mission.evaluation.run_plant``)."""
    with NodeIO(ctx.zenoh, ctx.run_id, ctx.host, ctx.node) as io:
        node = PlantNode(ctx, io)
        for o in observers:
            node.add_observer(o)
        try:
            node.run()
        except Exception as e:
            # A bug, not a simulation failure: the launcher must see "failed" (a plant
            # that only says "stopping" while it waits below keeps a run up forever).
            node.state, node.detail = "failed", f"{type(e).__name__}: {e}"
            log.exception("plant loop failed")
            raise
        finally:
            # Stay up, reporting the final state, until the launcher says stop:
            # it still has to query our statistics.
            while not io.stop_requested.wait(0.02):
                io.heartbeat(node.state if node.state in ("done", "failed") else "stopping",
                             node.plant.tick, node.plant.sim_time_s, node.detail)
