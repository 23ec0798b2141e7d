"""A mission's faults against its launch description: the checks that need the processes,
nodes and hosts a mission starts, and the ``--fault`` options added to its list."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from faults.spec import check_in_mission, parse_fault
from mission.config import MissionConfig
from rwlink.errors import ConfigError


def with_faults(cfg: MissionConfig, texts: Sequence[str]) -> MissionConfig:
    """``cfg`` with the faults of ``texts`` (the text form) after its own."""
    if not texts:
        return cfg
    n = len(cfg.faults)
    added = tuple(parse_fault(t, f"--fault[{i}]") for i, t in enumerate(texts))
    try:
        return dataclasses.replace(cfg, faults=cfg.faults + added)
    except ConfigError as e:
        raise ConfigError(f"--fault (after the mission's {n}): {e}") from None


def check_faults(cfg: MissionConfig) -> None:
    """Every fault's target among the mission's processes, nodes and hosts; a process
    fault's reaction possible (a restart needs a restartable process)."""
    if not cfg.faults:
        return
    from mission.launch import describe

    launch = describe(cfg)
    processes = [p.name for p in launch.processes]
    nodes = list(launch.node_names())
    hosts = sorted({p.host for p in launch.processes})
    check_in_mission(cfg.faults, cfg.duration_s, processes, nodes, hosts)
    for i, s in enumerate(cfg.faults):
        if s.kind.layer == "process" and cfg.supervision.policy == "restart":
            spec = launch.process(str(s.target))
            if not spec.restartable:
                raise ConfigError(
                    f"$.faults[{i}] {s.type}: process {s.target!r} cannot be restarted "
                    "(supervision.policy: restart); restartable processes: "
                    + ", ".join(p.name for p in launch.processes if p.restartable))


def check_launchable(cfg: MissionConfig) -> None:
    """A launched run injects no fault yet: its processes carry no injector, so a mission
    with faults is refused rather than run as if none had been asked for. The harness
    (``mission.harness``) injects them in process (docs/faults.md)."""
    if cfg.faults:
        raise ConfigError(
            f"$.faults: {len(cfg.faults)} fault(s) ({', '.join(s.type for s in cfg.faults)}); a launched "
            "run does not inject faults yet: run them in process with mission.harness "
            "(docs/faults.md)")
