"""The dependency rule (ARCHITECTURE.md section 10) holds: imports point down the layer
order, the package graph has no cycle, the onboard packages load no MuJoCo and nothing of
the plant, and parsing a mission loads none of the nodes."""

from __future__ import annotations

import ast
import fnmatch
import functools
import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: The layer order, written down once. Rows from the bottom; a package may import the
#: packages of the rows below its own and, in its own row and column, those listed before
#: it. Row 3 has two columns that never import each other: the onboard libraries and the
#: world's. ``actuator_emulator.protocol`` (the CAN protocol: DBC and codec) is a contract
#: of both sides of the wire and so sits in row 2, though it lives in the emulator's tree.
LAYERS: tuple[tuple[tuple[str, ...], ...], ...] = (
    (("rwlink",),),
    (("robot_model", "actuator_emulator.protocol", "motion", "faults"),),
    (("estimator", "controller", "planner", "perception"), ("robot_sim", "actuator_emulator")),
    (("mission",),),
)
#: Top-level directories that are not packages of the product: they may import anything.
NOT_LAYERED = ("tests", "benchmarks")
ONBOARD = ("estimator", "controller", "planner", "perception")

RANK = {unit: (row, col, i) for row, cols in enumerate(LAYERS)
        for col, units in enumerate(cols) for i, unit in enumerate(units)}


def _unit(module: str) -> str | None:
    """The declared unit a module belongs to (the longest declared prefix), None if none."""
    best = None
    for u in RANK:
        if (module == u or module.startswith(u + ".")) and (best is None or len(u) > len(best)):
            best = u
    return best


def _allowed(src: str, dst: str) -> bool:
    (rs, cs, i_s), (rd, cd, i_d) = RANK[src], RANK[dst]
    return rd < rs or (rd == rs and cd == cs and i_d < i_s)


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module) of every import in a file, the ones inside functions too."""
    tree = ast.parse(path.read_text(), str(path))
    me = _module_name(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module
            # ``from pkg import sub``: the submodule is what is imported, when it is one
            out += [(node.lineno, f"{mod}.{a.name}" if _is_module(f"{mod}.{a.name}") else mod)
                    for a in node.names]
    return out


def _is_module(name: str) -> bool:
    p = ROOT.joinpath(*name.split("."))
    return p.with_suffix(".py").is_file() or (p / "__init__.py").is_file()


def _first_party_files() -> list[Path]:
    tops = {u.split(".")[0] for u in RANK}
    return sorted(f for top in tops for f in (ROOT / top).rglob("*.py"))


@functools.cache
def _edges() -> dict[tuple[str, str], list[str]]:
    """{(importing unit, imported unit): ["file:line", ...]} across units."""
    edges: dict[tuple[str, str], list[str]] = {}
    for f in _first_party_files():
        src = _unit(_module_name(f))
        for line, mod in _imports(f):
            dst = _unit(mod)
            if dst is not None and dst != src:
                edges.setdefault((src, dst), []).append(f"{f.relative_to(ROOT)}:{line}")
    return edges


def test_every_first_party_package_has_its_place_in_the_layer_order():
    packages = {p.parent.name for p in ROOT.glob("*/__init__.py")} - set(NOT_LAYERED)
    assert packages == {u.split(".")[0] for u in RANK}
    # and is installed with the project
    find = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]["find"]
    assert all(any(fnmatch.fnmatch(p, pattern) for pattern in find["include"]) for p in packages)


def test_imports_follow_the_layer_order():
    edges = _edges()
    assert ("controller", "motion") in edges and ("mission", "robot_sim") in edges  # it sees them
    bad = [f"{src} -> {dst} ({', '.join(where)})" for (src, dst), where in sorted(edges.items())
           if not _allowed(src, dst)]
    assert not bad, "imports against the layer order:\n" + "\n".join(bad)


def test_no_onboard_package_reads_the_fault_list():
    """The robot's software notices a fault from its own inputs: the injectors (world
    side, harness) read the fault specs, the onboard packages never do."""
    bad = [f"{src} -> faults ({', '.join(where)})" for (src, dst), where in sorted(_edges().items())
           if dst == "faults" and src in ONBOARD]
    assert ("robot_sim", "faults") in _edges()  # it sees the injectors' imports
    assert not bad, "\n".join(bad)


def test_the_package_graph_has_no_cycle():
    graph: dict[str, set[str]] = {}
    for src, dst in _edges():
        graph.setdefault(src, set()).add(dst)
    state: dict[str, int] = {}  # 1: on the current path, 2: done

    def visit(u: str, path: list[str]) -> list[str] | None:
        state[u] = 1
        for v in sorted(graph.get(u, ())):
            if state.get(v) == 1:
                return [*path, u, v]
            if v not in state and (cycle := visit(v, [*path, u])):
                return cycle
        state[u] = 2
        return None

    for u in sorted(graph):
        if u not in state:
            cycle = visit(u, [])
            assert cycle is None, "import cycle: " + " -> ".join(cycle[cycle.index(cycle[-1]):])


def _fresh(code: str) -> list[str]:
    """Run ``code`` in a fresh interpreter at the repository root; its JSON output."""
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=110, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("package", ONBOARD)
def test_an_onboard_package_loads_no_mujoco_and_nothing_of_the_plant(package):
    loaded = _fresh(f"""
import importlib, json, pkgutil, sys
import {package} as p
for m in pkgutil.walk_packages(p.__path__, p.__name__ + "."):
    importlib.import_module(m.name)
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in ("mujoco", "robot_sim"))))
""")
    assert loaded == []


def test_parsing_every_shipped_mission_loads_none_of_the_nodes():
    loaded = _fresh("""
import json, sys
from mission.config import builtin_missions, load_mission
names = sorted(builtin_missions())
assert len(names) >= 5, names
for name in names:
    load_mission(name)
heavy = ("controller.wbc", "controller.locomotion_core", "planner.mpc", "planner.core",
         "estimator", "robot_sim.plant", "piqp", "pinocchio", "mujoco")
print(json.dumps(sorted(m for m in sys.modules if any(m == h or m.startswith(h + ".")
                                                      for h in heavy))))
""")
    assert loaded == []
