"""Closed loops in process: the plant and the onboard software in one Python process,
tick by tick in the launched run's lockstep order, with no Zenoh, sockets or children.

One tick k, sim time t_k = k * tick_s:

1. the plant senses at t_k (IMU; with ideal actuators also the joints' encoders);
2. emulated actuators: the drives take COMMAND(k-1), sample the joints at t_k and send
   STATE(k) to the drive master on in-process CAN (encoded frames, as on the buses);
   the loop reads the joints from the master;
3. the onboard step (by default the mission's locomotion loop: EKF + controller) gives
   the joint command of tick k;
4. the plant steps over [t_k, t_k+1] with what the actuators apply: the drives' output
   (emulated), or the command of tick k - ``command_latency_ticks`` (ideal: 1 as in the
   launched lockstep, where the command of tick k acts over tick k+1; 0 leaves the
   loop's compute time out);
5. ground truth at t_k+1, the fall check and the step crossings (as the plant node
   judges them for report.json);
6. the plan due at k+1 goes to the locomotion core (it has it for its next step);
7. at k % period == 0 the planner plans from the loop's output of tick k; its plan is
   due at k + latency;
8. the mission's user nodes (``nodes:``) whose clock has a message of tick k step on it
   (:class:`InProcessNodes`: the messages the launched nodes would get, built in process).

With the launched nodes' generators (the default: :func:`node_rng` of the ``plant``
and ``drives`` nodes) a run draws the numbers a launched lockstep run draws, in its
tick order, so that its ground truth follows the launched run's.
Ground truth is for the caller (evaluation, tests, diagnosis): the mission's loop and
planner only see what they see on the robot.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np

from actuator_emulator.bus_core import BusEmulator
from actuator_emulator.faults import INJECTED as DRIVE_INJECTED
from actuator_emulator.faults import DriveFaults
from actuator_emulator.protocol.codec import BUS_NAMES, CanCodec
from controller.drive_master import DriveMaster
from controller.locomotion_core import LocomotionCore
from controller.loop_shell import core_from_mission, state_message
from faults.can_unit import FaultInsertionUnit
from faults.spec import FaultSpec, parse_fault
from mission.config import MissionConfig, load_mission
from motion.plan import MpcPlan
from motion.plan_message import from_message, to_message
from planner.core import PlannerCore
from robot_sim.falls import FallTracker
from robot_sim.faults import INJECTED as PLANT_INJECTED
from robot_sim.faults import PlantFaults
from robot_sim.metrics import hash_pose
from robot_sim.plant import JointTargets, Plant, Sensing, Truth
from robot_sim.step_crossing import StepCrossings
from robot_sim.terrain import Element
from rwlink import plugins
from rwlink.config import positive
from rwlink.errors import ConfigError
from rwlink.messages import ImuSample, JointState, SensorFrame, TruthState
from rwlink.node_context import node_rng
from rwlink.nodes import Inputs, NodeSetup, check_outputs, resolve_schema

COMMAND_FIELDS = ("q_des", "dq_des", "tau_ff", "kp", "kd")
#: The fault types the in-process loop injects.
IN_PROCESS_FAULTS = (
    "can.frame_loss", "can.delay", "can.duplicate", "can.corrupt", "can.stale_counter",
    "can.bus_off", "can.babbling", "can.wrong_id", *DRIVE_INJECTED, *PLANT_INJECTED)
#: The control words' counter of the drives' bring-up exchange.
BRINGUP_COUNTER = 255


@dataclass(frozen=True)
class HarnessConfig:
    """What to run in process.

    mission: a built-in mission's name, a mission file, or a :class:`MissionConfig`.
    sets: dotted keys of the mission file set to YAML values
        (``"planner.mpc.swing_apex_m=0.1"``; a mission file only).
    terrain: replaces the mission's terrain (``robot_sim.terrain`` elements).
    actuators: ``ideal`` (the plant applies the joint command) or ``emulated`` (the
        drive emulators and the drive master on in-process CAN); None: the mission's.
    planner: the whole-body MPC on or off; None: as the mission says.
    seed: the run seed (the nodes' generators derive from it); None: the mission's.
    duration_s: sim time to run [s]; None: the mission's.
    command_latency_ticks: ideal actuators apply the command of tick k over tick
        k + 1 (1, the launched lockstep) or over tick k (0). The emulated drives
        take it at the next tick: 1 only.
    stop_after_fall_s: :meth:`ClosedLoop.run` ends this long [s] after the first fall
        (None: it runs on).
    faults: faults to inject besides the mission's (FaultSpec or the text form), the
        CAN (fault insertion unit on the in-process buses), drive, sensor and
        environment types (``IN_PROCESS_FAULTS``).
    """

    mission: str | Path | MissionConfig = "stand"
    sets: tuple[str, ...] = ()
    terrain: tuple[Element, ...] | None = None
    actuators: Literal["ideal", "emulated"] | None = None
    planner: bool | None = None
    seed: int | None = None
    duration_s: float | None = None
    command_latency_ticks: Literal[0, 1] = 1
    stop_after_fall_s: float | None = 0.3
    faults: tuple[FaultSpec | str, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.mission, str | Path | MissionConfig):
            raise ConfigError(f"mission={self.mission!r}: give a built-in mission's name, a "
                              "mission file or a MissionConfig")
        if self.sets and isinstance(self.mission, MissionConfig):
            raise ConfigError("sets change a mission file; change a MissionConfig with "
                              "dataclasses.replace")
        if self.actuators not in (None, "ideal", "emulated"):
            raise ConfigError(f"actuators={self.actuators!r}; valid choices: ideal, emulated")
        if self.command_latency_ticks not in (0, 1):
            raise ConfigError(f"command_latency_ticks={self.command_latency_ticks!r}; valid "
                              "choices: 0, 1")
        if self.duration_s is not None:
            positive("HarnessConfig", "duration_s", self.duration_s)
        if self.stop_after_fall_s is not None:
            positive("HarnessConfig", "stop_after_fall_s", self.stop_after_fall_s, allow_zero=True)


def resolve_mission(cfg: HarnessConfig) -> MissionConfig:
    """The mission ``cfg`` runs, validated, with its overrides applied."""
    m = cfg.mission if isinstance(cfg.mission, MissionConfig) else load_mission(
        cfg.mission, sets=cfg.sets)
    changes: dict[str, Any] = {}
    if cfg.seed is not None:
        changes["seed"] = cfg.seed
    if cfg.duration_s is not None:
        changes["duration_s"] = float(cfg.duration_s)
    if cfg.actuators is not None:
        changes["actuators"] = cfg.actuators
    if cfg.planner is not None:
        changes["planner"] = dataclasses.replace(m.planner, enabled=cfg.planner)
    if cfg.terrain is not None:
        changes["plant"] = dataclasses.replace(m.plant, terrain=tuple(cfg.terrain))
    if cfg.faults:
        changes["faults"] = m.faults + tuple(
            f if isinstance(f, FaultSpec) else parse_fault(f, f"faults[{i}]")
            for i, f in enumerate(cfg.faults))
    m = dataclasses.replace(m, **changes)
    for i, f in enumerate(m.faults):
        if f.type not in IN_PROCESS_FAULTS:
            raise ConfigError(f"faults[{i}] {f.type}: not injected in process; in-process "
                              f"types: {', '.join(IN_PROCESS_FAULTS)}")
        if m.actuators != "emulated" and f.kind.layer in ("can", "drive"):
            raise ConfigError(f"faults[{i}] {f.type}: needs actuators: emulated (the drives "
                              "and their buses)")
    if m.actuators == "emulated":
        if cfg.command_latency_ticks != 1:
            raise ConfigError("command_latency_ticks=0 with emulated actuators: the drives "
                              "take the command of tick k at tick k + 1")
        if m.can.layout != "per_leg":
            raise ConfigError(f"can.layout={m.can.layout!r}: the in-process drives exchange "
                              "the per_leg layout only")
    return m


@dataclass(frozen=True, eq=False)
class LoopInput:
    """What the onboard software gets at tick ``k`` (sim time ``t_s`` [s]).

    sensing: the plant's sensors at t_s. joint_*: the joint readings the loop uses
    (16,) each (the drive master's with emulated actuators, the encoders' otherwise).
    truth: ground truth at t_s, for loops under test that act on it; the mission's
    loop never reads it.
    """

    k: int
    t_s: float
    dt_s: float
    sensing: Sensing
    joint_pos_rad: np.ndarray
    joint_vel_radps: np.ndarray
    joint_tau_nm: np.ndarray
    truth: Truth


@dataclass(frozen=True, eq=False)
class Tick:
    """One tick run: its input, the onboard step's output (a LocomotionOutput for the
    mission's loop), ground truth at its end (t_s + dt_s) and whether that is a fall."""

    input: LoopInput
    output: Any
    truth: Truth
    fallen: bool


class Onboard(Protocol):
    """The software under test: one step per tick, returning the joint command (an object
    with ``q_des, dq_des, tau_ff, kp, kd``, (16,) each)."""

    def step(self, inp: LoopInput) -> Any: ...


class Planner(Protocol):
    """A planner clocked on the loop: plans at ticks k with k % period_ticks == 0 from the
    tick's output; the plan (None: none) is handed to the core at k + latency_ticks."""

    period_ticks: int
    latency_ticks: int

    def plan(self, tick: Tick, core: LocomotionCore) -> MpcPlan | None: ...


class LocomotionLoop:
    """The mission's locomotion loop: the core the locomotion node runs (EKF + controller,
    built by :func:`controller.loop_shell.core_from_mission`)."""

    def __init__(self, mission: MissionConfig) -> None:
        self.core, self.cfg = core_from_mission(mission.to_dict())
        self.master: DriveMaster | None = None  # the drive master, emulated actuators

    def step(self, inp: LoopInput) -> Any:
        s = inp.sensing
        return self.core.step(inp.t_s, inp.dt_s, s.imu_accel_mps2, s.imu_gyro_radps,
                              inp.joint_pos_rad, inp.joint_vel_radps, inp.joint_tau_nm,
                              master=self.master)


class MissionPlanner:
    """The planner node's core (``planner.node.PlannerCore``) as the mission configures it,
    fed the LocomotionState message the loop publishes, its plans through the wire
    message. ``timer``: a wall clock [s] for ``solve_ms`` (None: not timed)."""

    def __init__(self, mission: MissionConfig, timer: Callable[[], float] | None = None) -> None:
        cfg = mission.planner
        self.core = PlannerCore(cfg, mission.controller.locomotion.limits, mission.plant.tick_s)
        self.period_ticks, self.latency_ticks = cfg.period_ticks, cfg.latency_ticks
        self.timer = timer
        self.solve_ms: list[float] = []

    @property
    def statuses(self) -> dict[str, int]:
        return self.core.statuses

    def plan(self, tick: Tick, core: LocomotionCore) -> MpcPlan:
        inp = tick.input
        msg = state_message(tick.output, inp.k, inp.t_s, core.unusable_steps, 0.0,
                            inp.joint_pos_rad, inp.joint_vel_radps)
        t0 = self.timer() if self.timer is not None else 0.0
        plan = self.core.plan(msg)
        ms = (self.timer() - t0) * 1e3 if self.timer is not None else 0.0
        if self.timer is not None:
            self.solve_ms.append(ms)
        due = inp.k + self.latency_ticks
        return from_message(to_message(plan, due, inp.k, ms))


class InProcessDrives:
    """The four buses' drive emulators and the drive master exchanging encoded CAN frames
    in process, in the lockstep order: the drives take COMMAND(k-1), sample the joints
    at tick k and integrate over [k, k+1]; STATE(k) reports the tick instant (launched
    drives send it after integrating, with the same content).

    rngs: one generator per bus (LF, RF, LH, RH), as the launched drives node derives
    them (``node_rng(seed, "drives", bus index)``).
    """

    def __init__(self, plant: Plant, rngs: Sequence[np.random.Generator],
                 fiu: FaultInsertionUnit | None = None,
                 drive_faults: DriveFaults | None = None) -> None:
        self.plant = plant
        self.fiu = fiu if fiu is not None and not fiu.empty else None
        self.drive_faults = drive_faults if drive_faults is not None and not drive_faults.empty \
            else None
        codec = CanCodec()
        d = plant.desc
        rngs = list(rngs)
        if len(rngs) != len(BUS_NAMES):
            raise ConfigError(f"drive generators: {len(rngs)} given, one per bus "
                              f"({', '.join(BUS_NAMES)}) expected")
        self.cores = {b: BusEmulator(b, codec, d.position_lower[4 * i:4 * i + 4],
                                     d.position_upper[4 * i:4 * i + 4], r, plant.cfg.tick_s)
                      for i, (b, r) in enumerate(zip(BUS_NAMES, rngs, strict=True))}
        self.master = DriveMaster(codec)
        self.frames = 0
        self._outs: list[Any] = []
        if self.drive_faults is not None:
            self.drive_faults.attach(list(self.cores.values()))

    def _to_drives(self, counter: int, mode: str, q, dq, tau, kp, kd, t: float,  # noqa: ANN001
                   control: str | None = None) -> None:
        fiu = self.fiu
        for b, core in self.cores.items():
            frames = self.master.command_frames(b, counter, mode, q, dq, tau, kp, kd, t, control)
            if fiu is not None:
                frames = fiu.pass_frames(b, "to_drives", frames, t)
            for m in frames:
                core.on_frame(m)
                self.frames += 1

    def _to_master(self, counter: int, t: float) -> None:
        fiu = self.fiu
        for b, core in self.cores.items():
            frames = core.state_frames(counter, t)
            if fiu is not None:
                frames = fiu.pass_frames(b, "to_master", frames, t)
            for m in frames:
                self.master.on_frame(b, m)
                self.frames += 1

    def bring_up(self) -> None:
        """Control words until every drive is operational (RuntimeError if not)."""
        q = self.plant.truth().joint_pos_rad
        z = np.zeros(16)
        for i, core in enumerate(self.cores.values()):
            core.prepare(q[4 * i:4 * i + 4])
        for _ in range(20):
            self._to_drives(BRINGUP_COUNTER, "FREEZE", q, z, z, z, z, 0.0)
            for core in self.cores.values():
                core.apply_control_words_now()
            self._to_master(BRINGUP_COUNTER, 0.0)
            if self.master.all_operational():
                return
        raise RuntimeError("drives did not come up: " + ", ".join(self.master.not_operational()))

    def state(self, k: int, t_s: float, truth: Truth) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tick k at t_s with the joints' true state: the drives take COMMAND(k-1) and
        send STATE(k); the master's joint readings (q, dq, tau) (16,) each. A STATE(k)
        missing then counts a timeout at the master (its deadline is the tick)."""
        if self.drive_faults is not None:
            self.drive_faults.begin_tick(t_s, list(self.cores.values()), truth.joint_pos_rad)
        for i, core in enumerate(self.cores.values()):
            j = slice(4 * i, 4 * i + 4)
            core.begin_tick(t_s, truth.joint_pos_rad[j], truth.joint_vel_radps[j], (k - 1) & 0xFF)
        self._to_master(k & 0xFF, t_s)
        self._outs = [core.finish_tick() for core in self.cores.values()]
        self.master.mark_timeouts(k & 0xFF)
        self._q_true = truth.joint_pos_rad
        return self.master.joint_state()

    def command(self, k: int, t_s: float, cmd: JointTargets) -> None:
        """COMMAND(k): the joint command of tick k, JOINT_PD."""
        self._to_drives(k & 0xFF, "JOINT_PD", cmd.q_des, cmd.dq_des, cmd.tau_ff, cmd.kp, cmd.kd,
                        t_s)

    def applied(self) -> JointTargets:
        """What the drives apply to the plant over the tick (from :meth:`state`)."""
        out = JointTargets(*(np.concatenate([getattr(o, f) for o in self._outs])
                             for f in COMMAND_FIELDS))
        if self.drive_faults is not None:
            from actuator_emulator.drives import DriveCouplingOutput

            o = self.drive_faults.output(DriveCouplingOutput(*(getattr(out, f) for f in
                                                               COMMAND_FIELDS)), self._q_true)
            out = JointTargets(*(getattr(o, f) for f in COMMAND_FIELDS))
        return out


class InProcessNodes:
    """The mission's user nodes (``nodes:``) stepped in process on the loop's ticks.

    Each node is built as its shell builds it (``rwlink.nodes``: its class, its parsed
    Config, a NodeSetup). At tick k a node whose schedule triggers and whose clock
    topic has a message of tick k steps on it; its other subscriptions get the newest
    message of theirs so far (built-in topics and other user nodes' publications). The
    messages are the launched run's: the loop's LocomotionState every
    ``state_every_ticks`` (with the joints when a planner runs), the plant's
    SensorFrame (ideal) or ImuSample and JointState (emulated), ground truth.
    ``outputs[name]``: (tick, topic, message) of everything node ``name`` published.
    """

    def __init__(self, mission: MissionConfig) -> None:
        from mission.user_nodes import preflight, schema_of

        preflight(mission)
        self.mission = mission
        md = mission.to_dict()
        self.nodes: list[tuple[Any, Any, dict[str, type]]] = []  # (entry, core, schemas)
        self.outputs: dict[str, list[tuple[int, str, Any]]] = {}
        self.latest: dict[str, Any] = {}  # key -> newest message
        for i, n in enumerate(mission.nodes):
            cls, cfg = plugins.resolve(n.entry, "node", f"$.nodes[{i}].entry", n.params,
                                       params_where=f"$.nodes[{i}].params")
            setup = NodeSetup(n.name, n.host, mission.mode, mission.plant.tick_s, n.schedule,
                              mission.seed, cfg, md)
            publishes = {t: resolve_schema(s) for t, s in n.publishes.items()}
            for k in n.subscribes.values():
                resolve_schema(schema_of(mission, k))
            self.nodes.append((n, cls(setup), publishes))
            self.outputs[n.name] = []
        self.wanted = {k for n in mission.nodes for k in n.subscribes.values()}

    def _builtin(self, k: int, inp: LoopInput, out: Any, core: LocomotionCore) -> dict[str, Any]:
        m, t, want = self.mission, inp.t_s, self.wanted
        msgs: dict[str, Any] = {}
        s = inp.sensing
        if "world/plant/sensors" in want and m.actuators == "ideal":
            msgs["world/plant/sensors"] = SensorFrame(
                k, t, s.imu_accel_mps2.tolist(), s.imu_gyro_radps.tolist(),
                s.joint_pos_rad.tolist(), s.joint_vel_radps.tolist(), s.joint_tau_nm.tolist())
        if "world/plant/imu" in want and m.actuators == "emulated":
            msgs["world/plant/imu"] = ImuSample(k, t, s.imu_accel_mps2.tolist(),
                                                s.imu_gyro_radps.tolist())
        if "world/plant/joint_state" in want and m.actuators == "emulated":
            msgs["world/plant/joint_state"] = JointState(
                k, t, inp.truth.joint_pos_rad.tolist(), inp.truth.joint_vel_radps.tolist())
        if want & {"world/truth/state", "world/truth/preview"}:
            tr = inp.truth
            truth = TruthState(k, t, tr.base_pos_m.tolist(), tr.base_quat_wxyz.tolist(),
                               tr.base_linvel_mps.tolist(), tr.base_angvel_radps.tolist(),
                               tr.joint_pos_rad.tolist(), tr.joint_vel_radps.tolist(),
                               tr.joint_tau_nm.tolist(), tr.wheel_contact.tolist())
            msgs["world/truth/state"] = truth
            if k % 8 == 0:
                msgs["world/truth/preview"] = truth
        if "lpc/controller/state" in want and k % m.controller.state_every_ticks == 0:
            joints = (inp.joint_pos_rad, inp.joint_vel_radps) if m.planner.enabled else ()
            msgs["lpc/controller/state"] = state_message(out, k, t, core.unusable_steps, 0.0,
                                                         *joints)
        return msgs

    def tick(self, k: int, inp: LoopInput, out: Any, core: LocomotionCore) -> None:
        """Step the nodes due at tick ``k`` (after the loop's step of tick k)."""
        fresh = self._builtin(k, inp, out, core)
        self.latest.update(fresh)
        for n, node, publishes in self.nodes:
            clock_key = n.subscribes[n.clock_input]
            msg = fresh.get(clock_key)
            if msg is None or not n.schedule.triggers(k):
                continue
            messages = {name: self.latest.get(key) for name, key in n.subscribes.items()}
            messages[n.clock_input] = msg
            inputs = Inputs(k, msg.sim_time_s, n.schedule.due_tick(k), n.clock_input, messages)
            for topic, m in check_outputs(node.step(inputs), publishes, n.name).items():
                self.outputs[n.name].append((k, topic, m))
                self.latest[f"{n.host}/{n.name}/{topic}"] = m

    def core(self, name: str) -> Any:
        """The core of user node ``name``."""
        for n, node, _ in self.nodes:
            if n.name == name:
                return node
        raise KeyError(f"no user node {name!r}; nodes: {', '.join(self.outputs)}")


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Ground truth of the ticks run, one row per tick: at the end of tick k, i.e. at sim
    time ``t_s[k] + tick_s`` (``t_s``: the ticks' start times [s]). Positions (n, 3) W
    [m], quaternions (n, 4) wxyz, linear velocities (n, 3) W [m/s], angular velocities
    (n, 3) B [rad/s], wheel contacts (n, 4), ``fallen`` (n,): a fall at the row's
    instant. ``step_crossings``: each step up ahead of the start, as report.json's
    ``step_crossings`` (robot_sim.step_crossing). ``fall_events``: each fall's time,
    place and cause, as report.json's ``fall_events`` (robot_sim.falls)."""

    tick_s: float
    t_s: np.ndarray
    base_pos_m: np.ndarray
    base_quat_wxyz: np.ndarray
    base_linvel_mps: np.ndarray
    base_angvel_radps: np.ndarray
    wheel_contact: np.ndarray
    fallen: np.ndarray
    falls: int
    first_fall_s: float | None
    planner_statuses: dict[str, int]
    step_crossings: list[dict[str, Any]]
    fall_events: list[dict[str, Any]] = dataclasses.field(default_factory=list)

    @property
    def ticks(self) -> int:
        return len(self.t_s)

    def digest(self, every_ticks: int = 40) -> str:
        """The ground-truth digest report.json gives for the same run (the plant hashes
        the base pose at its ticks k % every_ticks == 0, k >= 1; row r is its tick r + 1)."""
        h = hashlib.sha256()
        for r in range(every_ticks - 1, self.ticks, every_ticks):
            hash_pose(h, self.base_pos_m[r], self.base_quat_wxyz[r])
        return h.hexdigest()

    def row_at(self, t_s: float) -> int:
        """The row of the truth sample at sim time ``t_s`` [s] (clipped to the run)."""
        return min(max(int(round(t_s / self.tick_s)) - 1, 0), self.ticks - 1)


class ClosedLoop:
    """The plant, the actuators and the onboard software of a mission (see the module doc).

    Args:
        cfg: what to run.
        onboard: the software under test (default: the mission's locomotion loop).
        planner: the planner (default: the mission's, if it is enabled); its plans go to
            the mission's locomotion core.
        plant_rng: the plant's generator (default: the launched plant node's).
        drive_rngs: one generator per bus (default: the launched drives node's).
        timer: a wall clock [s] the mission's planner times its solves with (None: none).
    """

    def __init__(self, cfg: HarnessConfig | None = None, *, onboard: Onboard | None = None,
                 planner: Planner | None = None, plant_rng: np.random.Generator | None = None,
                 drive_rngs: Sequence[np.random.Generator] | None = None,
                 timer: Callable[[], float] | None = None) -> None:
        self.cfg = cfg = cfg or HarnessConfig()
        self.mission = m = resolve_mission(cfg)
        self.tick_s = m.plant.tick_s
        self.ticks = m.ticks
        self.plant = Plant(m.plant, plant_rng if plant_rng is not None else node_rng(m.seed, "plant"))
        self.core: LocomotionCore | None = None
        if onboard is None:
            loop = LocomotionLoop(m)
            onboard, self.core = loop, loop.core
        self.onboard = onboard
        self.plant_faults = PlantFaults(m.faults, m.seed)
        self.fiu = FaultInsertionUnit(m.faults, m.seed)
        self.drive_faults = DriveFaults(m.faults, m.seed)
        if planner is None and m.planner.enabled and self.core is not None:
            planner = MissionPlanner(m, timer)
        if planner is not None and self.core is None:
            raise ConfigError("a planner needs the mission's locomotion loop (its plans go to "
                              "the locomotion core)")
        self.planner = planner
        self.nodes = (InProcessNodes(m) if m.nodes and self.core is not None else None)
        self.drives: InProcessDrives | None = None
        if m.actuators == "emulated":
            rngs = (drive_rngs if drive_rngs is not None
                    else [node_rng(m.seed, "drives", b) for b in range(len(BUS_NAMES))])
            self.drives = InProcessDrives(self.plant, rngs, self.fiu, self.drive_faults)
            self.drives.bring_up()
            if isinstance(onboard, LocomotionLoop):
                onboard.master = self.drives.master
        self.k = 0
        self.fall_tracker = FallTracker()
        self.first_fall_s: float | None = None
        self._truth = self.plant.truth()
        self.crossings = StepCrossings.for_terrain(m.plant.terrain, m.plant.start.x_m,
                                                   self.plant.desc.wheel.radius_m, self.tick_s)
        self._cross(self._truth)
        self._held = JointTargets.zero()  # ideal, latency 1: the command acting this tick
        self._due: dict[int, MpcPlan] = {}

    def step(self) -> Tick:
        """Run tick ``self.k`` (module doc) and return it."""
        k, dt, p = self.k, self.tick_s, self.plant
        t = k * dt
        truth0 = self._truth
        s = p.sense()
        pf = self.plant_faults
        if not pf.empty:
            self._events(t, truth0)
            a, g = pf.imu(t, s.imu_accel_mps2, s.imu_gyro_radps)
            s = dataclasses.replace(s, imu_accel_mps2=a, imu_gyro_radps=g)
            pf.before_step(t, p.model, p.data, dt)
        if self.drives is not None:
            q, dq, tau = self.drives.state(k, t, truth0)
        else:
            q, dq, tau = s.joint_pos_rad, s.joint_vel_radps, s.joint_tau_nm
        inp = LoopInput(k, t, dt, s, q, dq, tau, truth0)
        out = self.onboard.step(inp)
        # The command as sent at tick k (on the robot: a message, a CAN frame).
        cmd = JointTargets(*(np.array(getattr(out, f), dtype=float) for f in COMMAND_FIELDS))
        if self.drives is not None:
            self.drives.command(k, t, cmd)
            p.step(self.drives.applied())
        elif self.cfg.command_latency_ticks == 0:
            p.step(cmd)
        else:
            p.step(self._held)
            self._held = cmd
        if self.nodes is not None:
            self.nodes.tick(k, inp, out, self.core)
        truth = p.truth()
        cause = p.fall_cause(truth)
        fallen = cause is not None
        if self.fall_tracker.update(t, truth.base_pos_m, cause) and self.first_fall_s is None:
            self.first_fall_s = t
        self._truth = truth
        self._cross(truth)
        self.k += 1
        tick = Tick(inp, out, truth, fallen)
        if self.k in self._due:
            self.core.use_plan(self._due.pop(self.k))
        pl = self.planner
        if pl is not None and k % pl.period_ticks == 0:
            plan = pl.plan(tick, self.core)
            if plan is not None:
                self._due[k + pl.latency_ticks] = plan
                if self.k in self._due:  # latency 1: due at the next tick already
                    self.core.use_plan(self._due.pop(self.k))
        return tick

    def _events(self, t_s: float, truth: Truth) -> None:
        """Trigger events the injectors watch for (in the world, not on the robot)."""
        if float(np.linalg.norm(truth.base_linvel_mps[:2])) > 0.1:
            self.fiu.start_event("first_motion", t_s)
        if self.core is not None and self.core.stalls > 0:
            self.fiu.start_event("first_stall", t_s)

    def injections(self) -> dict[int, float]:
        """The fault list's index -> sim time [s] each fault first acted."""
        return {**self.fiu.injections(), **self.drive_faults.injections(),
                **self.plant_faults.injections()}

    def fault_report(self) -> list[dict[str, Any]]:
        """report.json's ``faults[]`` of the run so far (mission.fault_report)."""
        from mission.fault_report import fault_entries

        policy = self.core.safety if self.core is not None else None
        return fault_entries(self.mission.faults, self.injections(), policy,
                             self.fall_tracker.summary(), self.k * self.tick_s, self.tick_s)

    @property
    def falls(self) -> int:
        """Falls so far, each counted once until the robot is up again."""
        return self.fall_tracker.falls

    def _cross(self, truth: Truth) -> None:
        if self.crossings.active:
            self.crossings.update(self.plant.sim_time_s, truth.base_pos_m, truth.base_linvel_mps,
                                  self.plant.wheel_centres_m())

    def run(self, on_tick: Callable[[Tick], bool | None] | None = None) -> Trajectory:
        """Run the remaining ticks of the duration; ``on_tick(tick)`` after each (True:
        stop). Ends early ``stop_after_fall_s`` after the first fall."""
        rows: list[Truth] = []
        t_s: list[float] = []
        fallen: list[bool] = []
        after = self.cfg.stop_after_fall_s
        while self.k < self.ticks:
            tick = self.step()
            rows.append(tick.truth)
            t_s.append(tick.input.t_s)
            fallen.append(tick.fallen)
            if on_tick is not None and on_tick(tick):
                break
            if (after is not None and self.first_fall_s is not None
                    and tick.input.t_s > self.first_fall_s + after):
                break
        return self._trajectory(rows, t_s, fallen)

    def _trajectory(self, rows: Sequence[Truth], t_s: Sequence[float],
                    fallen: Sequence[bool]) -> Trajectory:
        def stack(name: str, width: int) -> np.ndarray:
            return np.array([getattr(r, name) for r in rows], dtype=float).reshape(-1, width)

        statuses = dict(getattr(self.planner, "statuses", {}) or {})
        return Trajectory(self.tick_s, np.array(t_s, dtype=float), stack("base_pos_m", 3),
                          stack("base_quat_wxyz", 4), stack("base_linvel_mps", 3),
                          stack("base_angvel_radps", 3),
                          np.array([r.wheel_contact for r in rows], dtype=bool).reshape(-1, 4),
                          np.array(fallen, dtype=bool), self.falls, self.first_fall_s, statuses,
                          self.crossings.summary(), self.fall_tracker.summary())


__all__ = ["ClosedLoop", "HarnessConfig", "InProcessDrives", "InProcessNodes", "LocomotionLoop",
           "LoopInput",
           "MissionPlanner", "Onboard", "Planner", "Tick", "Trajectory", "resolve_mission"]
