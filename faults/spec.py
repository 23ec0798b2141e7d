"""A fault spec: one injection, as a frozen record, and its two written forms.

The text form (``rollerwalk run MISSION --fault '...'``, or an item of a mission's
``faults:`` list)::

    can.frame_loss bus=LF p=0.3 at=4 for=1

the type first, then ``key=value`` pairs (YAML scalars): the target (the key the type
names: ``bus``, ``joint``, ``wheel``, ``imu``, ``process``, ...), the trigger and the
type's parameters. The mapping form is the same keys with ``type``::

    faults:
      - {type: can.frame_loss, bus: LF, p: 0.3, at: 4, for: 1}

Trigger keys: ``at`` (sim time [s] the fault starts) or ``event`` (it starts at the
first such event: ``first_stall``, ``first_motion``), ``for`` (how long it lasts [s];
omitted: to the end of the run, or one instant for an impulse), and for a windowed type
``p`` (probability per opportunity: per frame, per sample) or ``rate`` (events per
second, Poisson). Everything is checked before anything starts; a ConfigError names the
bad value and the valid ones.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import yaml

from faults.catalogue import TARGETS, FaultType, fault_type
from rwlink.errors import ConfigError

EVENTS: tuple[str, ...] = ("first_stall", "first_motion")
TRIGGER_KEYS: tuple[str, ...] = ("at", "event", "for", "p", "rate")


@dataclass(frozen=True)
class FaultSpec:
    """One fault to inject.

    type: the catalogue key (``can.frame_loss``). target: the target's name (None for a
    type without one). at_s: start [s] sim time (None: at ``event``). for_s: duration
    [s] (None: to the end of the run). p: probability per opportunity; rate_hz: events
    per second (windowed types; neither: p = 1). params: the type's parameters, every
    one (defaults filled in), sorted by name.
    """

    type: str
    target: str | None = None
    at_s: float | None = None
    event: str | None = None
    for_s: float | None = None
    p: float | None = None
    rate_hz: float | None = None
    params: tuple[tuple[str, Any], ...] = ()

    @property
    def kind(self) -> FaultType:
        return fault_type(self.type)

    def param(self, name: str) -> Any:
        for k, v in self.params:
            if k == name:
                return v
        raise KeyError(f"{self.type}: no parameter {name!r}")

    def active(self, t_s: float, start_s: float | None = None) -> bool:
        """Whether the fault acts at ``t_s`` [s]; ``start_s`` the start of an event
        trigger once the event happened (None: not yet)."""
        t0 = self.at_s if self.at_s is not None else start_s
        if t0 is None or t_s < t0 - 1e-12:
            return False
        return self.for_s is None or t_s < t0 + self.for_s - 1e-12

    def text(self) -> str:
        """The canonical text form (parses back to this spec)."""
        parts = [self.type]
        if self.target is not None:
            parts.append(f"{self.kind.target}={self.target}")
        for key, v in (("at", self.at_s), ("event", self.event), ("for", self.for_s),
                       ("p", self.p), ("rate", self.rate_hz)):
            if v is not None:
                parts.append(f"{key}={_fmt(v)}")
        parts += [f"{k}={_fmt(v)}" for k, v in self.params]
        return " ".join(parts)

    def to_config(self) -> str:
        """The form a resolved mission file writes (rwlink.config.to_dict)."""
        return self.text()


def _fmt(v: Any) -> str:
    if isinstance(v, float) and v.is_integer():
        return str(int(v)) if abs(v) < 1e15 else repr(v)
    return str(v)


def parse_text(text: str) -> dict[str, Any]:
    """The text form as the mapping form (values as YAML scalars)."""
    if not isinstance(text, str) or not text.strip():
        raise ConfigError(f"fault {text!r}: expected 'TYPE key=value ...', e.g. "
                          "'can.frame_loss bus=LF p=0.3 at=4 for=1'")
    head, *rest = text.split()
    out: dict[str, Any] = {"type": head}
    for item in rest:
        k, sep, v = item.partition("=")
        if not sep or not k:
            raise ConfigError(f"fault {text!r}: {item!r} is not key=value")
        if k in out:
            raise ConfigError(f"fault {text!r}: {k!r} given twice")
        try:
            out[k] = yaml.safe_load(v) if v else ""
        except yaml.YAMLError:
            out[k] = v
    return out


def _number(where: str, key: str, v: Any, lo: float | None = None, hi: float | None = None,
            integer: bool = False) -> float | int:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f"{where}: {key}={v!r} must be a finite number")
    if integer and not float(v).is_integer():
        raise ConfigError(f"{where}: {key}={v!r} must be a whole number")
    if lo is not None and v < lo:
        raise ConfigError(f"{where}: {key}={v!r} must be >= {lo}")
    if hi is not None and v > hi:
        raise ConfigError(f"{where}: {key}={v!r} must be <= {hi}")
    return int(v) if integer else float(v)


def from_mapping(data: Mapping[str, Any], where: str = "fault",
                 processes: Sequence[str] | None = None, nodes: Sequence[str] | None = None,
                 hosts: Sequence[str] | None = None) -> FaultSpec:
    """A spec from its mapping form, checked against the catalogue.

    processes / nodes / hosts: the launch description's names the ``process``, ``node``
    and ``host_pair`` targets must be among (None: not checked here).
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected 'TYPE key=value ...' or a mapping with 'type', "
                          f"got {data!r}")
    data = dict(data)
    if "type" not in data:
        raise ConfigError(f"{where}: 'type' is missing")
    t = fault_type(str(data.pop("type")))
    where = f"{where} {t.key}"
    target = None
    if t.target != "none":
        tk = t.target
        if tk not in data:
            raise ConfigError(f"{where}: its target {tk}= is missing")
        target = str(data.pop(tk))
        valid: Sequence[str] | None = TARGETS[tk] or None
        if tk == "process":
            valid = processes
        elif tk == "node":
            valid = nodes
        elif tk == "host_pair":
            a, sep, b = target.partition("-")
            known = hosts if hosts is not None else None
            if not sep or not a or not b or a == b:
                raise ConfigError(f"{where}: {tk}={target!r}: name two hosts, e.g. lpc-npc")
            if known is not None:
                for h in (a, b):
                    if h not in known:
                        raise ConfigError(f"{where}: host {h!r} is not in this mission; "
                                          f"valid: {', '.join(known)}")
            valid = None
        if valid is not None and target not in valid:
            raise ConfigError(f"{where}: {tk}={target!r} does not exist; valid: "
                              f"{', '.join(valid)}")
    at = data.pop("at", None)
    event = data.pop("event", None)
    dur = data.pop("for", None)
    p = data.pop("p", None)
    rate = data.pop("rate", None)
    if at is None and event is None:
        raise ConfigError(f"{where}: give its start, at=SECONDS or event=NAME "
                          f"({', '.join(EVENTS)})")
    if at is not None and event is not None:
        raise ConfigError(f"{where}: at= and event= both given; give one")
    if at is not None:
        at = _number(where, "at", at, lo=0.0)
    if event is not None and event not in EVENTS:
        raise ConfigError(f"{where}: event={event!r} is not known; valid: {', '.join(EVENTS)}")
    if dur is not None:
        dur = _number(where, "for", dur, lo=0.0)
    if (p is not None or rate is not None) and not t.windowed:
        raise ConfigError(f"{where}: takes no p= or rate= (it acts throughout its window); "
                          f"valid keys: {', '.join(_valid_keys(t))}")
    if p is not None and rate is not None:
        raise ConfigError(f"{where}: p= and rate= both given; give one")
    if p is not None:
        p = _number(where, "p", p, lo=0.0, hi=1.0)
    if rate is not None:
        rate = _number(where, "rate", rate, lo=0.0)
    params: dict[str, Any] = {}
    for prm in t.params:
        v = data.pop(prm.name, prm.default)
        if prm.choices:
            if v not in prm.choices:
                raise ConfigError(f"{where}: {prm.name}={v!r} is not valid; valid: "
                                  f"{', '.join(prm.choices)}")
        else:
            v = _number(where, prm.name, v, prm.minimum, prm.maximum,
                        integer=isinstance(prm.default, int))
        params[prm.name] = v
    if data:
        k = next(iter(data))
        raise ConfigError(f"{where}: unknown key {k!r}; valid keys: {', '.join(_valid_keys(t))}")
    return FaultSpec(t.key, target, at, event, dur, p, rate, tuple(sorted(params.items())))


def _valid_keys(t: FaultType) -> list[str]:
    keys = ([t.target] if t.target != "none" else []) + ["at", "event", "for"]
    if t.windowed:
        keys += ["p", "rate"]
    return keys + [p.name for p in t.params]


def parse_fault(item: str | Mapping[str, Any], where: str = "fault", **names: Any) -> FaultSpec:
    """One fault from its text or mapping form (see the module doc)."""
    data = parse_text(item) if isinstance(item, str) else item
    return from_mapping(data, where, **names)


def parse_faults(value: Any, path: str = "$.faults") -> tuple[FaultSpec, ...]:
    """A mission's ``faults:`` list (the ``parse`` hook of its field)."""
    if value is None:
        return ()
    if isinstance(value, FaultSpec):
        return (value,)
    if not isinstance(value, (list, tuple)):
        raise ConfigError(f"{path}: expected a list of faults, got {value!r}")
    return tuple(v if isinstance(v, FaultSpec) else parse_fault(v, f"{path}[{i}]")
                 for i, v in enumerate(value))


def check_in_mission(specs: Sequence[FaultSpec], duration_s: float,
                     processes: Sequence[str] | None = None,
                     nodes: Sequence[str] | None = None,
                     hosts: Sequence[str] | None = None, path: str = "$.faults") -> None:
    """Checks that need the mission: every start within its duration, and the process,
    node and host targets among its launch description's."""
    for i, s in enumerate(specs):
        where = f"{path}[{i}] {s.type}"
        if s.at_s is not None and s.at_s >= duration_s:
            raise ConfigError(f"{where}: at={_fmt(s.at_s)} s is outside the mission "
                              f"(duration_s={_fmt(duration_s)} s); valid: 0 <= at < "
                              f"{_fmt(duration_s)}")
        tk = s.kind.target
        names = {"process": processes, "node": nodes}.get(tk)
        if names is not None and s.target not in names:
            raise ConfigError(f"{where}: {tk}={s.target!r} does not exist in this mission; "
                              f"valid: {', '.join(names)}")
        if tk == "host_pair" and hosts is not None:
            for h in str(s.target).split("-"):
                if h not in hosts:
                    raise ConfigError(f"{where}: host {h!r} is not in this mission; valid: "
                                      f"{', '.join(hosts)}")


def seed_sequence(run_seed: int, index: int) -> list[int]:
    """The entropy of fault ``index``'s generator in a run of ``run_seed``: seeded from
    both, so a fault's draws depend on neither the others' nor the nodes' streams."""
    return [int(run_seed) & 0xFFFFFFFF, 0xFA017, int(index)]
