"""User software by name: a node, a controller or an estimator named in a mission file.

A name is either a *reference* ``package.module:Class`` (importable from the process'
``sys.path``) or the name of an *entry point* that an installed distribution declares in
one of the groups below (``[project.entry-points."rollerwalk.controllers"]`` in its
``pyproject.toml``), so that a package installed with pip provides one by name.

What a name resolves to is a *plugin class*:

- ``Config`` (optional class attribute): a frozen dataclass; the mission file's
  ``params`` for it are parsed into it strictly (``rwlink.config.from_dict``: an unknown
  key or a bad value names its path);
- ``__init__(self, setup)``: one argument, the setup its host hands in (``setup.config``
  is the parsed ``Config``, or None);
- the methods of its kind (``step`` for every kind; an estimator also ``initialize``).

Checking a name (:func:`check_name`) reads installed metadata only and imports nothing;
loading it (:func:`load`) imports the module; :func:`check_class` holds the class to the
interface before anything is built. Every error names the bad value and the valid
choices.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.metadata
import inspect
import re
from collections.abc import Sequence
from typing import Any

from rwlink.config import from_dict
from rwlink.errors import ConfigError

#: Entry point groups, by what they provide.
GROUPS: dict[str, str] = {
    "node": "rollerwalk.nodes",
    "controller": "rollerwalk.controllers",
    "estimator": "rollerwalk.estimators",
}
_REFERENCE = re.compile(r"^[A-Za-z_][\w]*(\.[A-Za-z_][\w]*)*:[A-Za-z_][\w]*(\.[A-Za-z_][\w]*)*$")


def is_reference(name: str) -> bool:
    """True for a ``module:attribute`` reference (as opposed to an entry point name)."""
    return bool(_REFERENCE.match(name))


def _group(kind: str) -> str:
    try:
        return GROUPS[kind]
    except KeyError:
        raise ConfigError(f"plugin kind {kind!r}; valid: {', '.join(GROUPS)}") from None


def entry_point_names(kind: str) -> list[str]:
    """Names installed in the entry point group of ``kind`` (sorted, nothing imported)."""
    return sorted({ep.name for ep in importlib.metadata.entry_points(group=_group(kind))})


def _choices(kind: str, builtins: Sequence[str]) -> str:
    installed = entry_point_names(kind)
    parts = [*builtins]
    parts.append(f"an entry point of {_group(kind)} ("
                 + (", ".join(installed) if installed else "none installed") + ")")
    parts.append("or package.module:Class")
    return ", ".join(parts)


def check_name(name: Any, kind: str, where: str, builtins: Sequence[str] = ()) -> str:
    """``name`` if it is a built-in choice, a well-formed reference or an installed entry
    point of ``kind``; otherwise a ConfigError at ``where`` listing the valid choices.
    Imports nothing."""
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{where}={name!r}: expected a name; valid: {_choices(kind, builtins)}")
    if name in builtins or is_reference(name) or name in entry_point_names(kind):
        return name
    if ":" in name:
        raise ConfigError(f"{where}={name!r} is not a reference of the form package.module:Class")
    raise ConfigError(f"{where}={name!r}: no such {kind}; valid: {_choices(kind, builtins)}")


def load(name: str, kind: str, where: str) -> Any:
    """Import what ``name`` (a reference or an entry point of ``kind``) designates."""
    if is_reference(name):
        module, _, attr = name.partition(":")
        try:
            obj: Any = importlib.import_module(module)
        except ImportError as e:
            raise ConfigError(f"{where}={name!r}: cannot import {module!r} ({e}); a module "
                              "must be importable from the run's sys.path (PYTHONPATH)") from None
        for part in attr.split("."):
            try:
                obj = getattr(obj, part)
            except AttributeError:
                public = sorted(a for a in dir(obj) if not a.startswith("_"))
                raise ConfigError(f"{where}={name!r}: {module} has no {attr!r}; it defines: "
                                  f"{', '.join(public) or 'nothing public'}") from None
        return obj
    eps = [ep for ep in importlib.metadata.entry_points(group=_group(kind)) if ep.name == name]
    if not eps:
        raise ConfigError(f"{where}={name!r}: no such {kind}; valid: {_choices(kind, ())}")
    try:
        return eps[0].load()
    except Exception as e:  # the distribution's own import failed
        raise ConfigError(f"{where}={name!r}: entry point {eps[0].value!r} of "
                          f"{_group(kind)} failed to load: {type(e).__name__}: {e}") from None


def check_class(obj: Any, kind: str, where: str, methods: Sequence[str] = ("step",)) -> type:
    """``obj`` if it implements the plugin interface (module doc); otherwise a ConfigError
    saying what is missing."""
    what = f"{where}: {getattr(obj, '__module__', '?')}.{getattr(obj, '__qualname__', obj)!s}"
    need = f"a {kind} is a class with __init__(self, setup) and " + ", ".join(
        f"{m}()" for m in methods)
    if not inspect.isclass(obj):
        raise ConfigError(f"{what} is a {type(obj).__name__}, not a class; {need} "
                          "(docs/nodes.md)")
    missing = [m for m in methods if not callable(getattr(obj, m, None))]
    if missing:
        raise ConfigError(f"{what} does not implement the {kind} interface: no "
                          f"{', '.join(missing)}(); {need} (docs/nodes.md)")
    try:
        inspect.signature(obj).bind(None)
    except TypeError:
        raise ConfigError(f"{what}: __init__ must take one argument (the setup); {need}") from None
    except ValueError:  # no signature to inspect (a builtin): take it on trust
        pass
    cfg = getattr(obj, "Config", None)
    if cfg is not None and not (inspect.isclass(cfg) and dataclasses.is_dataclass(cfg)):
        raise ConfigError(f"{what}.Config must be a dataclass (the type its params are "
                          f"parsed into), got {cfg!r}")
    return obj


def parse_config(cls: type, params: Any, where: str) -> Any:
    """``params`` parsed into ``cls.Config`` (None if it declares none and ``params`` is
    empty; a ConfigError if it declares none and ``params`` are given)."""
    cfg = getattr(cls, "Config", None)
    if cfg is None:
        if params:
            raise ConfigError(f"{where}: {cls.__qualname__} takes no params (it declares no "
                              f"Config), got {', '.join(map(str, params))}")
        return None
    return from_dict(cfg, params, where)


def resolve(name: str, kind: str, where: str, params: Any = None,
            methods: Sequence[str] = ("step",), params_where: str | None = None
            ) -> tuple[type, Any]:
    """Load, check and parse: (the plugin class, its parsed config). ``where`` names the
    setting that gave ``name``, ``params_where`` (default: ``where``'s sibling
    ``params``) the one that gave ``params``."""
    cls = check_class(load(name, kind, where), kind, where, methods)
    if params_where is None:
        params_where = f"{where.rpartition('.')[0] or where}.params"
    return cls, parse_config(cls, params or {}, params_where)


__all__ = ["GROUPS", "check_class", "check_name", "entry_point_names", "is_reference", "load",
           "parse_config", "resolve"]
