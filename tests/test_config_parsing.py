"""Strict config parsing (rwlink.config) and the mission file (mission.config)."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Optional

import numpy as np
import pytest
import yaml

from mission.config import MissionConfig, builtin_missions, load_mission
from rwlink.clock import Schedule
from rwlink.config import from_dict, positive, positive_fields, to_dict
from rwlink.errors import ConfigError


@dataclass(frozen=True)
class Inner:
    b: int = 1
    c: str = "x"


def _parse_csv(value: Any, path: str) -> tuple[str, ...]:
    if not isinstance(value, str):
        raise ConfigError(f"{path}: expected a comma-separated string, got {value!r}")
    return tuple(v.strip() for v in value.split(","))


@dataclass(frozen=True)
class Outer:
    a: Inner = field(default_factory=Inner)
    color: Literal["red", "green"] = "red"
    count: int = 0
    gain: float = 1.0
    flag: bool = False
    pair: tuple[int, str] = (0, "")
    many: tuple[float, ...] = ()
    maybe: Optional[int] = None  # noqa: UP045 -- typing.Optional on purpose
    maybe2: float | None = None
    tags: tuple[str, ...] = field(default=(), metadata={"parse": _parse_csv})
    extra: dict[str, Any] = field(default_factory=dict)
    sched: Schedule = field(default_factory=Schedule)


@dataclass(frozen=True)
class Required:
    name: str
    level: Literal[1, 2, 3] = 1


def _err(cls: type, data: Any) -> str:
    with pytest.raises(ConfigError) as e:
        from_dict(cls, data)
    return str(e.value)


def test_defaults_and_none_mean_empty_mapping() -> None:
    assert from_dict(Outer, {}) == Outer()
    assert from_dict(Outer, None) == Outer()
    msg = _err(Outer, [1, 2])
    assert msg.startswith("$: expected a mapping")


def test_unknown_key_names_path_and_valid_keys() -> None:
    msg = _err(Outer, {"a": {"b": 2, "zz": 1}})
    assert msg.startswith("$.a.zz: unknown key"), msg
    assert "valid keys: b, c" in msg
    msg = _err(Outer, {"colour": "red"})
    assert msg.startswith("$.colour: unknown key"), msg
    valid = msg.split("valid keys: ")[1].split(", ")
    assert valid == sorted(Outer.__dataclass_fields__)


def test_literal_lists_valid_choices() -> None:
    msg = _err(Outer, {"color": "blue"})
    assert msg == "$.color: 'blue' is not valid; valid choices: red, green"
    assert from_dict(Outer, {"color": "green"}).color == "green"
    # Equal is not enough: True == 1 and 1.0 == 1, but neither is the integer choice 1.
    assert from_dict(Required, {"name": "n", "level": 2}).level == 2
    for bad in (True, 1.0, "1"):
        msg = _err(Required, {"name": "n", "level": bad})
        assert msg.startswith("$.level:") and "valid choices: 1, 2, 3" in msg


def test_scalar_typing() -> None:
    assert from_dict(Outer, {"count": 3}).count == 3
    got = from_dict(Outer, {"gain": 1})
    assert got.gain == 1.0 and type(got.gain) is float
    assert from_dict(Outer, {"flag": True}).flag is True
    for key, bad in [("count", True), ("count", 1.5), ("count", "3"), ("gain", True),
                     ("gain", "1.0"), ("gain", None), ("flag", 1), ("flag", "yes"),
                     ("a", 3), ("sched", "x")]:
        msg = _err(Outer, {key: bad})
        assert msg.startswith(f"$.{key}:"), (key, bad, msg)
    assert _err(Outer, {"a": {"c": 5}}).startswith("$.a.c: expected a string")
    msg = _err(Outer, {"gain": 10**400})  # a YAML integer beyond the float range
    assert msg.startswith("$.gain:")


def test_nested_dataclass_and_post_init_errors() -> None:
    got = from_dict(Outer, {"a": {"b": 5}, "sched": {"period_ticks": 2, "latency_ticks": 0}})
    assert got.a == Inner(5, "x")
    assert got.sched == Schedule(2, 0)
    # A __post_init__ ConfigError is prefixed with the dataclass' path.
    msg = _err(Outer, {"sched": {"period_ticks": 0}})
    assert msg.startswith("$.sched: period_ticks=0 must be >= 1"), msg


def test_tuples() -> None:
    got = from_dict(Outer, {"pair": [3, "z"], "many": [1, 2.5]})
    assert got.pair == (3, "z") and got.many == (1.0, 2.5)
    assert isinstance(got.many, tuple) and all(type(v) is float for v in got.many)
    assert from_dict(Outer, {"many": []}).many == ()
    assert _err(Outer, {"pair": [1]}) == "$.pair: expected 2 items, got 1"
    assert _err(Outer, {"pair": [1, "a", 2]}) == "$.pair: expected 2 items, got 3"
    assert _err(Outer, {"pair": ["1", "a"]}).startswith("$.pair[0]: expected an integer")
    assert _err(Outer, {"many": [1.0, "x"]}).startswith("$.many[1]: expected a number")
    assert _err(Outer, {"many": "1,2"}).startswith("$.many: expected a list")


def test_optional() -> None:
    assert from_dict(Outer, {"maybe": None}).maybe is None
    assert from_dict(Outer, {"maybe": 4}).maybe == 4
    assert from_dict(Outer, {"maybe2": 4}).maybe2 == 4.0
    assert from_dict(Outer, {"maybe2": None}).maybe2 is None
    assert _err(Outer, {"maybe": "4"}).startswith("$.maybe: expected an integer")
    assert _err(Outer, {"maybe2": True}).startswith("$.maybe2: expected a number")


def test_parse_hook_takes_over() -> None:
    assert from_dict(Outer, {"tags": "a, b,c"}).tags == ("a", "b", "c")
    # The hook gets the key path for its messages; the default parser is not used.
    assert _err(Outer, {"tags": ["a"]}) == (
        "$.tags: expected a comma-separated string, got ['a']")


def test_dict_field_is_a_copy() -> None:
    data = {"extra": {"k": [1]}}
    got = from_dict(Outer, data)
    assert got.extra == {"k": [1]} and got.extra is not data["extra"]
    assert _err(Outer, {"extra": [1]}).startswith("$.extra: expected a mapping")


def test_missing_required_key() -> None:
    assert _err(Required, {}) == "$.name: required key is missing"
    assert _err(Required, {"level": 2}) == "$.name: required key is missing"
    assert from_dict(Required, {"name": "n"}) == Required("n")


def test_to_dict_round_trip() -> None:
    cfg = Outer(Inner(3, "q"), "green", 2, 0.5, True, (1, "p"), (1.0, 2.0), 7, None, (),
                {"z": 1}, Schedule(4, 2))
    plain = to_dict(cfg)
    assert plain["pair"] == [1, "p"] and plain["sched"] == {"period_ticks": 4,
                                                             "latency_ticks": 2}
    # Survives YAML (lists, not tuples) and comes back equal.
    plain.pop("tags")  # the hook parses a string form, not the tuple
    assert from_dict(Outer, yaml.safe_load(yaml.safe_dump(plain))) == cfg


# -- the mission file -------------------------------------------------------------------


def test_builtin_stand_mission_loads_and_round_trips() -> None:
    assert "stand" in builtin_missions()
    m = load_mission("stand")
    assert isinstance(m, MissionConfig)
    assert m.name == "stand" and m.mode == "lockstep" and m.actuators == "emulated"
    assert m.controller.period_ticks == 1 and m.controller.latency_ticks == 1
    assert m.ticks == 4000
    plain = m.to_dict()
    assert plain["plant"]["terrain"][0]["type"] == "flat"
    assert from_dict(MissionConfig, yaml.safe_load(yaml.safe_dump(plain))) == m


def test_overrides() -> None:
    m = load_mission("stand", mode="realtime", seed=None, duration_s=2)
    assert m.mode == "realtime" and m.seed == 0 and m.duration_s == 2.0
    with pytest.raises(ConfigError, match=r"\$\.mode: 'x' is not valid"):
        load_mission("stand", mode="x")


def _write(tmp_path: Path, extra: str) -> Path:
    p = tmp_path / "m.yaml"
    p.write_text("name: t\n" + extra)
    return p


def _mission_err(path: Path) -> str:
    with pytest.raises(ConfigError) as e:
        load_mission(str(path))
    msg = str(e.value)
    assert msg.startswith(f"{path}: "), msg  # names the file
    return msg


def test_mission_unknown_top_level_key(tmp_path: Path) -> None:
    msg = _mission_err(_write(tmp_path, "durration_s: 3\n"))
    assert "$.durration_s: unknown key" in msg
    valid = msg.split("valid keys: ")[1].split(", ")
    assert "duration_s" in valid and "plant" in valid and "mode" in valid


def test_mission_bad_mode(tmp_path: Path) -> None:
    msg = _mission_err(_write(tmp_path, "mode: fast\n"))
    assert "$.mode: 'fast' is not valid; valid choices: lockstep, realtime" in msg


def test_mission_bad_nested_key(tmp_path: Path) -> None:
    msg = _mission_err(_write(tmp_path, "plant:\n  imu:\n    foo: 1\n"))
    assert "$.plant.imu.foo: unknown key" in msg
    assert "accel_noise_density" in msg.split("valid keys: ")[1]


def test_mission_bad_terrain_type(tmp_path: Path) -> None:
    msg = _mission_err(_write(tmp_path, "plant:\n  terrain:\n    - type: lava\n"))
    assert "$.plant.terrain" in msg and "terrain[0].type 'lava' is unknown" in msg
    choices = msg.split("valid types: ")[1].split(", ")
    assert "flat" in choices and "stairs" in choices


def test_mission_other_rejections(tmp_path: Path) -> None:
    assert "$.seed: expected an integer" in _mission_err(_write(tmp_path, "seed: true\n"))
    assert "duration_s" in _mission_err(_write(tmp_path, "duration_s: 0\n"))
    msg = _mission_err(_write(tmp_path, "actuators: hydraulic\n"))
    assert "$.actuators" in msg and "emulated, ideal" in msg
    msg = _mission_err(_write(tmp_path, "can: {interface: virtual}\n"))
    assert "$.can.interface" in msg and "udp_multicast, socketcan" in msg
    assert "channels for LF" in _mission_err(_write(tmp_path, "can: {interface: socketcan}\n"))
    assert "$.name: required key is missing" in _mission_err(_only(tmp_path, "mode: lockstep\n"))
    assert "not valid YAML" in _mission_err(_only(tmp_path, "name: [\n"))
    assert "mapping" in _mission_err(_only(tmp_path, "- 1\n- 2\n"))


def _only(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "o.yaml"
    p.write_text(text)
    return p


def test_unknown_mission_lists_builtins() -> None:
    with pytest.raises(ConfigError) as e:
        load_mission("nope")
    msg = str(e.value)
    assert "'nope'" in msg
    listed = re.search(r"built-in missions: (.*)$", msg)
    assert listed is not None
    assert listed.group(1).split(", ") == sorted(builtin_missions())
    assert "stand" in listed.group(1)


def test_step_reflex_and_loop_stall_params_come_from_the_mission() -> None:
    from controller.config import ControllerConfig
    from planner.config import PlannerConfig

    pc = from_dict(PlannerConfig, {"step_reflex": True, "step_reflex_params": {
        "high_apex_m": 0.3, "step_swing_s": 0.4, "stall": {"min_speed_mps": 0.3}}},
        "$.planner")
    assert pc.step_reflex_params.high_apex_m == 0.3 and pc.step_reflex_params.step_swing_s == 0.4
    assert pc.step_reflex_params.stall.min_speed_mps == 0.3
    assert not PlannerConfig().step_reflex  # off by default
    cc = from_dict(ControllerConfig, {"locomotion": {"stall": {"min_speed_mps": 0.3},
                                                     "brake_hind_mps2": 3.0}}, "$.controller")
    assert cc.locomotion.stall.min_speed_mps == 0.3 and cc.locomotion.brake_hind_mps2 == 3.0
    with pytest.raises(ConfigError, match="step_swing"):
        from_dict(PlannerConfig, {"step_reflex_params": {"step_swing": 0.4}}, "$.planner")


def test_mpc_params_come_from_the_mission_and_reach_the_planner() -> None:
    from motion.plan_frame import DriveLimits
    from planner.config import MpcParams, PlannerConfig
    from planner.core import PlannerCore

    pc = from_dict(PlannerConfig, {"enabled": True, "mpc": {
        "swing_apex_m": 0.15, "weights": {"force": 2e-4}, "solver": {"qp_max_iter": 40}}},
        "$.planner")
    core = PlannerCore(pc, DriveLimits())
    assert core.mpc.params.swing_apex_m == 0.15 and core.mpc.params.weights.force == 2e-4
    assert core.mpc.params.solver.qp_max_iter == 40
    assert PlannerConfig().mpc == MpcParams()  # the defaults unchanged
    with pytest.raises(ConfigError, match=r"\$\.planner\.mpc\.swing_apx: unknown key.*swing_apex_m"):
        from_dict(PlannerConfig, {"mpc": {"swing_apx": 0.15}}, "$.planner")
    with pytest.raises(ConfigError, match="integrator.*valid choices: euler, rk2"):
        from_dict(PlannerConfig, {"mpc": {"integrator": "rk4"}}, "$.planner")
    with pytest.raises(ConfigError, match="swing_apex_m=-0.1"):
        from_dict(PlannerConfig, {"mpc": {"swing_apex_m": -0.1}}, "$.planner")


@pytest.mark.parametrize("value", [1, 0.25, np.float64(2.0), np.array(3.0), np.int64(4), 1e300])
def test_positive_takes_finite_numbers_above_zero(value: Any) -> None:
    out = positive("Rec", "gain", value)
    assert isinstance(out, float) and out == float(value)


@pytest.mark.parametrize("value", [0, 0.0, -1e-12, -3, float("nan"), float("inf"), -float("inf"),
                                   10**400, True, np.bool_(True), "1", None, (1.0,),
                                   np.array([1.0])])
def test_positive_rejects_naming_field_value_and_rule(value: Any) -> None:
    with pytest.raises(ConfigError) as err:
        positive("Rec", "gain", value)
    assert str(err.value) == f"Rec.gain={value!r}: must be a finite number > 0"


def test_positive_allow_zero_takes_zero_only_as_the_bound() -> None:
    assert positive("Rec", "gain", 0, allow_zero=True) == 0.0
    with pytest.raises(ConfigError, match=r"^Rec\.gain=-0\.5: must be a finite number >= 0$"):
        positive("Rec", "gain", -0.5, allow_zero=True)
    with pytest.raises(ConfigError, match=r"^tau_s=-1: must be a finite number > 0$"):
        positive("", "tau_s", -1)  # a bare argument: no owner


def test_positive_fields_names_the_record() -> None:
    @dataclass(frozen=True)
    class Rec:
        a: float = 1.0
        b: float = -2.0

    positive_fields(Rec(), "a")
    with pytest.raises(ConfigError, match=r"^Rec\.b=-2\.0: must be a finite number > 0$"):
        positive_fields(Rec(), "a", "b")
    with pytest.raises(ConfigError, match=r"^section\.b=-2\.0"):
        positive_fields(Rec(), "b", owner="section")


def _records() -> list[tuple[Any, str, str]]:
    from actuator_emulator.drives.params import FirmwareParams, SeaParams
    from controller.wbc.params import TaskGains, WbcParams
    from estimator.params import SlipDetectionParams
    from planner.config import MpcParams
    from planner.gait_generation import GaitGenerationParams
    from robot_model import ImuParams, WheelParams

    return [(WbcParams, "dt_s", "WbcParams"), (TaskGains, "swing_kp", "TaskGains"),
            (SeaParams, "gear_ratio", "SeaParams"), (FirmwareParams, "command_timeout_s", "FirmwareParams"),
            (SlipDetectionParams, "on_mps", "slip"), (MpcParams, "horizon_s", "MpcParams"),
            (GaitGenerationParams, "dt_s", "GaitGenerationParams"), (WheelParams, "radius_m", "WheelParams"),
            (ImuParams, "rate_hz", "imu"), (Schedule, "latency_ticks", "Schedule")]


@pytest.mark.parametrize("cls,name,owner", _records())
def test_parameter_records_check_positive_fields_with_the_one_rule(cls: Any, name: str,
                                                                    owner: str) -> None:
    """Parameter records of every layer reject a negative field with the same message."""
    with pytest.raises(ConfigError, match=rf"^{owner}\.{name}=-7: must be a finite number >=? 0$"):
        cls(**{name: -7})


def test_load_mission_sets_dotted_keys_to_yaml_values() -> None:
    m = load_mission("stand", sets=("plant.start.x_m=1.5", "controller.type=wbc",
                                    "plant.terrain=[{type: flat, friction: 0.5}]"))
    assert m.plant.start.x_m == 1.5 and m.controller.type == "wbc"
    assert m.plant.terrain[0].friction == 0.5
    for bad, fragment in (("seed", "expected dotted.key=value"), ("=1", "expected dotted"),
                          ("seed=[1", "not valid YAML"), ("seed.x=1", "seed is not a mapping"),
                          ("plant.stat.x_m=1", r"plant\.stat: unknown key")):
        with pytest.raises(ConfigError, match=fragment):
            load_mission("stand", sets=(bad,))
