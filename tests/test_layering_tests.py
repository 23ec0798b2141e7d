"""The tests depend on the product only: nothing under tests/ imports ``benchmarks``.

The benchmarks are scripts for ``make bench`` (speed figures, diagnosis runs); what a
test needs from them belongs in the product (e.g. the in-process closed loop of
``mission.harness``). Imports are read from the syntax tree: ``import benchmarks...``,
``from benchmarks... import``, ``importlib.import_module("benchmarks...")``,
``__import__("benchmarks...")`` and ``python -m benchmarks...`` command lines.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
FORBIDDEN = "benchmarks"


def _is_forbidden(module: str | None) -> bool:
    return module is not None and (module == FORBIDDEN or module.startswith(FORBIDDEN + "."))


def benchmark_imports(source: str, filename: str = "<test>") -> list[str]:
    """``file:line: what`` for every use of the benchmarks package in ``source``."""
    found = []
    for node in ast.walk(ast.parse(source, filename)):
        what = None
        if isinstance(node, ast.Import):
            what = next((a.name for a in node.names if _is_forbidden(a.name)), None)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and _is_forbidden(node.module):
            what = node.module
        elif isinstance(node, ast.Call):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", None)
            args = [a.value for a in node.args if isinstance(a, ast.Constant)
                    and isinstance(a.value, str)]
            if name in ("import_module", "__import__") and args and _is_forbidden(args[0]):
                what = args[0]
        elif isinstance(node, ast.List | ast.Tuple):  # a command line: [..., "-m", "benchmarks.x"]
            items = [e.value if isinstance(e, ast.Constant) else None for e in node.elts]
            for a, b in zip(items, items[1:], strict=False):
                if a == "-m" and isinstance(b, str) and _is_forbidden(b):
                    what = b
        if what is not None:
            found.append(f"{filename}:{node.lineno}: {what}")
    return found


def test_no_test_file_imports_benchmarks() -> None:
    files = sorted(TESTS.rglob("*.py"))
    assert len(files) > 10, files  # the scan sees the test suite
    found = [hit for p in files for hit in benchmark_imports(p.read_text(), str(p.relative_to(TESTS)))]
    assert found == [], "tests must not use the benchmarks package:\n" + "\n".join(found)


@pytest.mark.parametrize("source", [
    "import benchmarks",
    "import benchmarks.step_up_replica as r",
    "import os, benchmarks.run",
    "from benchmarks.step_up_replica import run",
    "from benchmarks import run",
    "import importlib\nimportlib.import_module('benchmarks.run')",
    "__import__('benchmarks')",
    "import subprocess, sys\nsubprocess.run([sys.executable, '-m', 'benchmarks.run'])",
    "def f():\n    from benchmarks.mpc_bench import main\n    main()",
])
def test_the_scan_finds_each_form_of_import(source: str) -> None:
    assert len(benchmark_imports(source)) == 1, source


@pytest.mark.parametrize("source", [
    "import benchmarking",
    "from mission.harness import ClosedLoop",
    "from . import benchmarks",  # a relative module of that name is not the package
    "x = 'benchmarks are make bench figures'",
    "import subprocess\nsubprocess.run(['python', '-m', 'mission.cli'])",
])
def test_the_scan_leaves_other_imports_alone(source: str) -> None:
    assert benchmark_imports(source) == [], source
