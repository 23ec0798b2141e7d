"""Locating and parsing the ANYmal C description installed by ``example-robot-data``.

The URDF is never downloaded: it is looked up among the files of the installed
``example-robot-data`` distribution (cmeel layout), then in the cmeel prefix next to the
``pinocchio``/``example_robot_data`` packages. :class:`ModelError` lists every searched path.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import logging
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

from rwlink.errors import ModelError

log = logging.getLogger(__name__)

URDF_RELPATH = Path("share/example-robot-data/robots/anymal_c_simple_description/urdf/anymal.urdf")


def _candidates() -> list[Path]:
    out: list[Path] = []
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        dist = None
    if dist is not None:
        suffix = URDF_RELPATH.as_posix()
        for f in dist.files or ():
            if f.as_posix().endswith(suffix):
                out.append(Path(dist.locate_file(f)))
        out.append(Path(dist.locate_file(Path("cmeel.prefix") / URDF_RELPATH)))
    for p in sys.path:
        if p:
            out.append(Path(p) / "cmeel.prefix" / URDF_RELPATH)
    spec = importlib.util.find_spec("example_robot_data")
    if spec is not None and spec.origin:
        # cmeel.prefix/lib/pythonX.Y/site-packages/example_robot_data/__init__.py
        out.append(Path(spec.origin).parents[4] / URDF_RELPATH)
    seen: set[Path] = set()
    return [p for p in out if not (p in seen or seen.add(p))]


def find_anymal_urdf() -> Path:
    """Path of the installed ANYmal C (simple) URDF.

    Raises:
        ModelError: not found; the message lists the searched paths.
    """
    cands = _candidates()
    for p in cands:
        if p.is_file():
            log.debug("ANYmal C URDF found at %s", p)
            return p
    raise ModelError(
        "ANYmal C URDF not found (is example-robot-data installed?). Searched:\n  "
        + "\n  ".join(str(p) for p in cands)
    )


def load_source_urdf() -> ET.Element:
    """Parse the original (unmodified) ANYmal C URDF -> its ``<robot>`` root element (a fresh copy)."""
    path = find_anymal_urdf()
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as e:
        raise ModelError(f"cannot parse {path}: {e}") from e
