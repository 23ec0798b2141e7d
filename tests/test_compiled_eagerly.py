"""Every numba kernel compiles when its module is imported, never on a first call.

A lazily compiled kernel would compile inside the first tick of a running loop: seconds
without a heartbeat on a fresh checkout (no cache yet), and the supervisor ends the run
as hung (seen: "node drives is hung or gone"). Explicit signatures prevent that.
"""

from __future__ import annotations

import importlib
import json
import pkgutil
import subprocess
import sys
from pathlib import Path

import numba.core.registry
import pytest

PACKAGES = ("actuator_emulator", "robot_sim", "controller", "estimator", "planner", "rwlink",
            "mission")


def _dispatchers():
    found = []
    for pkg in PACKAGES:
        root = importlib.import_module(pkg)
        for info in pkgutil.walk_packages(root.__path__, pkg + "."):
            if ".dashboard" in info.name:
                continue
            mod = importlib.import_module(info.name)
            for name, obj in vars(mod).items():
                if isinstance(obj, numba.core.registry.CPUDispatcher) and obj.__module__ == mod.__name__:
                    found.append((f"{mod.__name__}.{name}", obj))
    return found


@pytest.mark.slow  # a fresh interpreter, as a child process
def test_kernels_exist_and_are_compiled_on_import():
    """In a fresh interpreter (in this one, an earlier test may have called a kernel)."""
    code = ("import json, tests.test_compiled_eagerly as t; "
            "print(json.dumps([(n, bool(d.signatures)) for n, d in t._dispatchers()]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=Path(__file__).resolve().parents[1], timeout=300)
    found = json.loads(out.stdout.strip().splitlines()[-1])
    assert len(found) >= 9, found  # drive, firmware and plant kernels
    lazy = [n for n, compiled in found if not compiled]
    assert not lazy, f"compiled on first call (give them signatures): {lazy}"


@pytest.mark.parametrize("name", ["fw_control", "take_commands"])
def test_a_wrong_dtype_is_an_error_not_a_new_compilation(name):
    import numpy as np

    from actuator_emulator.drives import firmware, kernels

    fn = getattr(firmware, name, None) or getattr(kernels, name)
    with pytest.raises(TypeError):
        fn(*[np.zeros(3, dtype=np.float32)] * (8 if name == "fw_control" else 7))
