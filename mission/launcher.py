"""``rollerwalk run``: launch, supervise and end a mission; write its run folder."""

from __future__ import annotations

import json
import logging
import secrets
import signal
import time
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import yaml
import zenoh

from mission.config import MissionConfig
from mission.launch import LaunchDescription, describe
from mission.processes import ManagedProcess, stop_all
from mission.progress import Progress
from mission.report import empty_report, merge_node, write_report
from mission.supervisor import Supervisor
from rwlink.codec import encode
from rwlink.keys import key
from rwlink.messages import Control
from rwlink.session import ZenohSettings, free_loopback_endpoint, open_session

log = logging.getLogger(__name__)
POLL_S = 0.05


class Interrupted(Exception):
    """SIGINT or SIGTERM reached the launcher."""


@dataclass
class Fault:
    spec: str
    injected_at_s: float | None
    detected_at_s: float | None
    reaction: str
    recovered: bool | None
    detected_wall_unix: float = field(default_factory=time.time)

    def as_dict(self) -> dict[str, Any]:
        return dict(vars(self))


def make_run_dir(out: Path, mission: str) -> tuple[str, Path]:
    """A fresh ``<out>/<stamp>-<mission>`` folder and the run id used in keys."""
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    run_id = f"{stamp}-{secrets.token_hex(3)}"
    run_dir = out / f"{run_id}-{mission}"
    (run_dir / "logs").mkdir(parents=True)
    return run_id, run_dir


def _open_hub(router: str | None) -> tuple[zenoh.Session, ZenohSettings]:
    """The launcher's session, and the settings the nodes connect with."""
    if router:
        child = ZenohSettings(connect=(router,), mode="client")
        return open_session(child), child
    last: Exception | None = None
    for _ in range(5):  # the free port may be taken between probe and bind
        endpoint = free_loopback_endpoint()
        try:
            hub = open_session(ZenohSettings(listen=(endpoint,)))
        except Exception as e:  # zenoh raises ZError on a failed listen
            last = e
            continue
        return hub, ZenohSettings(connect=(endpoint,))
    raise RuntimeError(f"could not open the run's Zenoh endpoint: {last}")


class Launcher:
    """Runs one mission to its end. Use ``run()`` once."""

    def __init__(self, mission: MissionConfig, out: Path, progress: Progress,
                 viewer: str = "none") -> None:
        self.m = mission
        self.out = out
        self.progress = progress
        self.launch: LaunchDescription = describe(mission, viewer)
        self.faults: list[Fault] = []
        self.procs: list[ManagedProcess] = []

    def _write_run_files(self, run_id: str, run_dir: Path, child: ZenohSettings) -> None:
        (run_dir / "mission.yaml").write_text(yaml.safe_dump(self.m.to_dict(), sort_keys=False))
        (run_dir / "launch.json").write_text(self.launch.to_json())
        child.write(str(run_dir / "zenoh.json5"))
        context = {
            "run_id": run_id, "run_dir": str(run_dir), "mode": self.m.mode,
            "tick_s": self.m.plant.tick_s, "duration_s": self.m.duration_s, "seed": self.m.seed,
            "zenoh": {"connect": list(child.connect), "listen": list(child.listen),
                      "mode": child.mode},
            "mission": self.m.to_dict(),
        }
        (run_dir / "context.json").write_text(json.dumps(context, indent=2))

    def run(self) -> tuple[dict[str, Any], Path]:
        t_wall0 = time.monotonic()
        run_id, run_dir = make_run_dir(self.out, self.m.name)
        report = empty_report(self.m.name, self.m.mode, self.m.seed)
        report["run_id"], report["run_dir"] = run_id, str(run_dir)
        prev = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

        def on_signal(signum: int, _f: object) -> None:
            raise Interrupted(signal.Signals(signum).name)

        for s in prev:
            signal.signal(s, on_signal)
        hub = sup = None
        failure: str | None = None
        try:
            hub, child = _open_hub(self.m.zenoh.router)
            self._write_run_files(run_id, run_dir, child)
            sup = Supervisor(hub, run_id, self.launch.node_names())
            self.procs = [ManagedProcess(p, run_dir) for p in self.launch.processes]
            for p in self.procs:
                p.start()
            failure = self._supervise(sup, t_wall0)
        except Interrupted as e:
            failure = f"interrupted by {e}"
        finally:
            for s, h in prev.items():
                signal.signal(s, h)
        # From here on a second Ctrl-C must not leave children behind: ignore it.
        old_int = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            final = sup.snapshot() if sup is not None else {}
            stats = self._collect_stats(hub, run_id) if hub is not None else {}
            if hub is not None:
                ctl = key(run_id, "operator", "mission", "control")
                for _ in range(3):
                    hub.put(ctl, encode(Control("stop", failure or "mission complete")))
            stop_all(self.procs)
        finally:
            if sup is not None:
                sup.close()
            if hub is not None:
                hub.close()
            signal.signal(signal.SIGINT, old_int)
        self._fill_report(report, stats, failure, time.monotonic() - t_wall0,
                          sup.decode_errors if sup else 0, final)
        write_report(run_dir / "report.json", report)
        return report, run_dir

    # -- supervision -------------------------------------------------------------
    def _supervise(self, sup: Supervisor, t_wall0: float) -> str | None:
        sv = self.m.supervision
        started = False
        t_start = time.monotonic()
        restart_pending: dict[str, Fault] = {}
        per_node = {n.name: max(p.stale_after_s, sv.stale_after_s) for p in self.launch.processes
                    if p.stale_after_s is not None for n in p.nodes}
        while True:
            time.sleep(POLL_S)
            snap = sup.snapshot()
            plant = snap["plant"]
            self.progress.update(plant.sim_time_s, plant.state, snap, time.monotonic() - t_wall0)
            for name, fault in list(restart_pending.items()):
                if snap[name].last_beat_wall is not None:
                    fault.recovered = True
                    del restart_pending[name]
            if plant.state == "done":
                self._await_last_tick(sup, plant.tick)
                return None
            if plant.state == "failed":
                return f"plant failed: {plant.detail}"
            if not started:
                if all(s.last_beat_wall is not None for s in snap.values()):
                    started = True
                elif time.monotonic() - t_start > sv.startup_timeout_s:
                    missing = [n for n, s in snap.items() if s.last_beat_wall is None]
                    return f"startup timeout: no heartbeat from {', '.join(missing)}"
            problems = self._process_problems(snap) + [
                (self._process_of(node), what)
                for node, what in sup.problems(sv.stale_after_s, per_node)]
            if not problems:
                continue
            culprit, what = problems[0]
            fault = Fault(what, None, plant.sim_time_s, "abort", False)
            self.faults.append(fault)
            if not culprit.spec.critical:  # e.g. the dashboard: note it, run on without it
                fault.reaction = "ignored"
                log.warning("%s: non-critical process %s dropped", what, culprit.spec.name)
                culprit.kill_now()
                culprit.stop(0.0)
                self.procs.remove(culprit)
                for n in culprit.spec.nodes:
                    sup.forget(n.name)
                continue
            if (sv.policy == "restart" and culprit.spec.restartable
                    and culprit.restarts < sv.max_restarts):
                fault.reaction = "restart"
                log.warning("%s: restarting process %s", what, culprit.spec.name)
                culprit.kill_now()
                culprit.stop(0.0)
                culprit.restarts += 1
                for n in culprit.spec.nodes:
                    sup.reset(n.name)
                    restart_pending[n.name] = fault
                culprit.start()
                continue
            return what

    @staticmethod
    def _await_last_tick(sup: Supervisor, last_tick: int, timeout_s: float = 1.0) -> None:
        """Give the other nodes a moment to handle the final tick, so that their
        statistics (queried next) cover the whole run."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if all(s.tick >= last_tick for n, s in sup.snapshot().items() if n != "plant"):
                return
            time.sleep(POLL_S / 5)

    def _process_problems(self, snap: dict[str, Any]) -> list[tuple[ManagedProcess, str]]:
        """Processes that exited, each with what its failed nodes said (their last
        heartbeat: the error, e.g. of a user node's step)."""
        out = []
        for p in self.procs:
            rc = p.returncode()
            if rc is not None:
                nodes = ", ".join(n.name for n in p.spec.nodes)
                what = f"process {p.spec.name} ({nodes}) exited with code {rc}"
                failed = [f"node {n.name} failed: {snap[n.name].detail}" for n in p.spec.nodes
                          if n.name in snap and snap[n.name].state == "failed"]
                out.append((p, "; ".join(failed) + f" ({what})" if failed else what))
        return out

    def _process_of(self, node: str) -> ManagedProcess:
        return next(p for p in self.procs if any(n.name == node for n in p.spec.nodes))

    # -- the end -------------------------------------------------------------------
    def _collect_stats(self, hub: zenoh.Session, run_id: str) -> dict[str, dict[str, Any]]:
        stats: dict[str, dict[str, Any]] = {}
        try:
            for reply in hub.get(f"rw/{run_id}/*/*/stats", timeout=2.0):
                if reply.ok is None:
                    continue
                node = str(reply.ok.key_expr).split("/")[3]
                try:
                    stats[node] = json.loads(reply.ok.payload.to_bytes())
                except ValueError:
                    log.warning("unreadable stats from %s", node)
        except Exception:
            log.exception("stats query failed")
        return stats

    def _fill_report(self, report: dict[str, Any], stats: dict[str, dict[str, Any]],
                     failure: str | None, wall_s: float, own_decode_errors: int,
                     final: dict[str, Any] | None = None) -> None:
        plant = stats.get("plant", {})
        metrics = plant.get("plant_metrics", {})
        for k in ("sim_time_s", "ground_truth_digest", "distance_m", "mean_speed_mps",
                  "max_speed_mps", "cot_mech", "falls", "final_base_pos_m"):
            report[k] = metrics.get(k, plant.get(k))
        report["fall_events"] = metrics.get("fall_events") or []
        report["tracking"]["base_height_rmse_m"] = metrics.get("base_height_rmse_m")
        report["step_crossings"] = plant.get("step_crossings") or []
        evaluation = plant.get("evaluation") or {}
        report["tracking"].update(evaluation.get("tracking") or {})
        report["estimator"].update(evaluation.get("estimator") or {})
        pl = evaluation.get("planner") or {}
        if pl.get("gait") is not None:
            report["planner"]["gait"] = pl["gait"]
        if pl.get("prediction_samples"):
            report["nodes"].setdefault("planner", {}).update(
                prediction_error_m=pl["prediction_error_m"],
                prediction_error_std_m=pl["prediction_error_std_m"],
                prediction_samples=pl["prediction_samples"])
            report["planner"].update({k: pl[k] for k in ("prediction_error_m",
                                                         "prediction_error_std_m",
                                                         "prediction_samples",
                                                         "prediction_samples_command_varied")})
        if evaluation.get("contact"):
            report["estimator"]["contact_precision"] = evaluation["contact"].get("precision")
            report["estimator"]["contact_recall"] = evaluation["contact"].get("recall")
        report["wall_time_s"] = wall_s
        report["loop_wall_time_s"] = plant.get("loop_wall_time_s")
        if report["sim_time_s"] and plant.get("loop_wall_time_s"):
            report["rtf"] = report["sim_time_s"] / plant["loop_wall_time_s"]
        for name, s in stats.items():
            merge_node(report, name, s)
            for other, sub in s.get("also", {}).items():  # nodes sharing a loop
                merge_node(report, other, sub)
            bus = s.get("can_bus")
            if bus:
                report["can"][bus["bus"]] = {k: v for k, v in bus.items() if k != "bus"}
        for producer, misses in plant.get("deadline_misses_by_producer", {}).items():
            report["nodes"].setdefault(producer, {})["deadline_misses"] = misses
        for name, st in (final or {}).items():  # a node that failed has no stats to give
            if st.state == "failed" and name != "plant":
                merge_node(report, name, {"state": "failed", "error": st.detail})
        merge_node(report, "mission", {"decode_errors": own_decode_errors, "deadline_misses": 0})
        report["faults"] = [f.as_dict() for f in self.faults]
        if failure is None and not plant:
            failure = "no statistics from the plant"
        if failure is None and (report["falls"] or 0) > 0:
            failure = f"the robot fell ({report['falls']} falls)"
        report["ok"] = failure is None
        report["failure_reason"] = failure
        report["mission_result"] = {"completed": failure is None,
                                    "restarts": sum(p.restarts for p in self.procs)}
