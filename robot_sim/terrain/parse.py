"""Parse mission-file terrain entries into elements.

An entry is a mapping with a ``type`` (see :data:`~.elements.ELEMENT_TYPES`) and that
element's fields, e.g. ``{type: incline, start_x_m: 2.0, length_m: 3.0, angle_deg: 10,
plateau_m: 1.0, width_m: 3.0}``. Every problem raises :class:`~rwlink.errors.ConfigError`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from rwlink.errors import ConfigError

from .elements import ELEMENT_TYPES, Element


def valid_keys(kind: str) -> tuple[str, ...]:
    """Field names accepted for element type ``kind`` (besides ``type``)."""
    return tuple(f.name for f in dataclasses.fields(ELEMENT_TYPES[kind]))


def _required_keys(kind: str) -> tuple[str, ...]:
    return tuple(
        f.name
        for f in dataclasses.fields(ELEMENT_TYPES[kind])
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    )


def element_from_config(item: Any, where: str = "terrain") -> Element:
    """One element from one mission-file entry; ``where`` prefixes error messages."""
    if not isinstance(item, Mapping):
        raise ConfigError(f"{where} must be a mapping with a 'type', got {item!r}")
    choices = ", ".join(sorted(ELEMENT_TYPES))
    if "type" not in item:
        raise ConfigError(f"{where} has no 'type'; valid types: {choices}")
    kind = item["type"]
    if not isinstance(kind, str) or kind not in ELEMENT_TYPES:
        raise ConfigError(f"{where}.type {kind!r} is unknown; valid types: {choices}")
    keys = valid_keys(kind)
    fields: dict[str, Any] = {}
    for key, value in item.items():
        if key == "type":
            continue
        if key not in keys:
            raise ConfigError(
                f"{where} ({kind}): unknown key {key!r}; valid keys: {', '.join(keys)}"
            )
        fields[key] = value
    missing = [k for k in _required_keys(kind) if k not in fields]
    if missing:
        raise ConfigError(
            f"{where} ({kind}): missing key(s) {', '.join(missing)}; valid keys: {', '.join(keys)}"
        )
    try:
        return ELEMENT_TYPES[kind](**fields)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def terrain_from_config(items: Any) -> tuple[Element, ...]:
    """Elements from a mission file's ``terrain`` list (a list of mappings)."""
    if not isinstance(items, (list, tuple)):
        raise ConfigError(f"terrain must be a list of mappings, got {items!r}")
    return tuple(element_from_config(item, f"terrain[{i}]") for i, item in enumerate(items))
