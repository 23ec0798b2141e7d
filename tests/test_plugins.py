"""User classes by name (rwlink.plugins): references and entry points resolve to classes
that implement their interface, or are rejected naming the bad value and the choices.
Entry points come from a distribution installed into a temporary sys.path entry (a real
``.dist-info`` folder that importlib.metadata reads)."""

from __future__ import annotations

import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

import pytest

from rwlink import plugins
from rwlink.errors import ConfigError


@dataclass(frozen=True)
class _Cfg:
    gain: float = 1.0


class GoodNode:
    Config = _Cfg

    def __init__(self, setup) -> None:  # noqa: ANN001
        self.setup = setup

    def step(self, inputs):  # noqa: ANN001, ANN201
        return None


class NoStep:
    def __init__(self, setup) -> None:  # noqa: ANN001
        pass


class TwoArgs:
    def __init__(self, setup, other) -> None:  # noqa: ANN001
        pass

    def step(self, inputs):  # noqa: ANN001, ANN201
        return None


class BadConfig:
    Config = {"gain": 1.0}

    def __init__(self, setup) -> None:  # noqa: ANN001
        pass

    def step(self, inputs):  # noqa: ANN001, ANN201
        return None


def make_node(setup):  # noqa: ANN001, ANN201 - a function, not a class
    return GoodNode(setup)


def _err(fn, *args, **kw) -> str:  # noqa: ANN001
    with pytest.raises(ConfigError) as e:
        fn(*args, **kw)
    return str(e.value)


@pytest.fixture
def installed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A distribution ``rw-userpkg`` on sys.path declaring one entry point per group."""
    pkg = tmp_path / "rw_userpkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(textwrap.dedent("""
        class Node:
            def __init__(self, setup):
                pass
            def step(self, inputs):
                return None

        class Broken:
            pass
    """))
    info = tmp_path / "rw_userpkg-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: rw-userpkg\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(textwrap.dedent("""
        [rollerwalk.nodes]
        user_node = rw_userpkg:Node
        broken_node = rw_userpkg:Broken
        missing_node = rw_userpkg:Nowhere

        [rollerwalk.controllers]
        user_pd = rw_userpkg:Node
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    sys.modules.pop("rw_userpkg", None)


def test_references_and_builtins_pass_the_name_check_without_importing():
    assert plugins.check_name("impedance", "controller", "type", ("impedance", "wbc")) == "impedance"
    assert plugins.check_name("no_such_pkg.mod:Cls", "node", "entry") == "no_such_pkg.mod:Cls"
    assert "no_such_pkg" not in sys.modules


@pytest.mark.parametrize("bad", ["wcb", "", 3, "pkg.mod:", "pkg mod:X"])
def test_a_bad_name_is_rejected_naming_the_valid_choices(bad):
    msg = _err(plugins.check_name, bad, "controller", "type", ("impedance", "wbc"))
    assert repr(bad) in msg
    if bad != "pkg.mod:" and bad != "pkg mod:X":
        assert "impedance, wbc" in msg and "rollerwalk.controllers" in msg
        assert "package.module:Class" in msg


def test_a_reference_loads_and_checks(monkeypatch):
    cls, cfg = plugins.resolve(f"{__name__}:GoodNode", "node", "$.nodes[0].entry", {"gain": 2.0})
    assert cls is GoodNode and cfg == _Cfg(2.0)


def test_load_errors_name_what_is_wrong():
    assert "cannot import 'no_such_pkg_xyz'" in _err(plugins.load, "no_such_pkg_xyz:X", "node", "e")
    msg = _err(plugins.load, f"{__name__}:Nowhere", "node", "e")
    assert "has no 'Nowhere'" in msg and "GoodNode" in msg  # what the module defines


@pytest.mark.parametrize("name, what", [
    ("NoStep", "does not implement the node interface: no step()"),
    ("make_node", "is a function, not a class"),
    ("TwoArgs", "__init__ must take one argument"),
    ("BadConfig", "Config must be a dataclass"),
])
def test_a_class_that_does_not_implement_the_interface_is_rejected(name, what):
    assert what in _err(plugins.resolve, f"{__name__}:{name}", "node", "$.nodes[0].entry")


def test_an_estimator_needs_initialize_as_well():
    msg = _err(plugins.resolve, f"{__name__}:GoodNode", "estimator", "$.estimator.type", None,
               ("initialize", "step"))
    assert "no initialize()" in msg


def test_params_are_parsed_strictly_into_the_config():
    msg = _err(plugins.resolve, f"{__name__}:GoodNode", "node", "$.nodes[0].entry", {"gian": 1})
    assert "$.nodes[0].params.gian: unknown key; valid keys: gain" in msg
    msg = _err(plugins.resolve, f"{__name__}:NoStep", "node", "$.nodes[0].entry")
    assert "no step()" in msg


def test_params_for_a_class_without_config_are_rejected():
    class Plain:
        def __init__(self, setup) -> None:  # noqa: ANN001
            pass

        def step(self, inputs):  # noqa: ANN001, ANN201
            return None

    assert "takes no params" in _err(plugins.parse_config, Plain, {"x": 1}, "$.params")
    assert plugins.parse_config(Plain, {}, "$.params") is None


def test_entry_points_of_an_installed_distribution_resolve(installed):
    assert plugins.entry_point_names("node") == ["broken_node", "missing_node", "user_node"]
    assert plugins.entry_point_names("controller") == ["user_pd"]
    assert plugins.check_name("user_node", "node", "entry") == "user_node"
    cls, cfg = plugins.resolve("user_node", "node", "$.nodes[0].entry")
    assert cls.__module__ == "rw_userpkg" and cfg is None
    # the name check lists what is installed
    msg = _err(plugins.check_name, "user_nod", "node", "entry")
    assert "no such node" in msg and "broken_node, missing_node, user_node" in msg
    assert "user_pd" in _err(plugins.check_name, "user_p", "controller", "type", ("wbc",))


def test_a_broken_entry_point_is_rejected_naming_it(installed):
    assert "does not implement the node interface" in _err(
        plugins.resolve, "broken_node", "node", "$.nodes[0].entry")
    msg = _err(plugins.resolve, "missing_node", "node", "$.nodes[0].entry")
    assert "rw_userpkg:Nowhere" in msg and "failed to load" in msg
    assert "(user_pd)" in _err(plugins.load, "nope", "controller", "type")
