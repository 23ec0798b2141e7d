"""The fault catalogue and the fault spec's two written forms: every type has its place,
the text and mapping forms parse to one record and back, and bad input is refused before
anything starts, naming the bad value and the valid choices."""

from __future__ import annotations

import dataclasses

import pytest
from typer.testing import CliRunner

from faults import BY_KEY, CATALOGUE, LAYERS, FaultSpec, parse_fault, parse_faults
from mission.cli import app
from mission.config import load_mission
from mission.fault_plan import check_faults, with_faults
from rwlink.config import to_dict
from rwlink.errors import ConfigError


def test_the_catalogue_has_twenty_types_or_more_across_the_six_layers():
    assert len(CATALOGUE) >= 20
    assert {t.layer for t in CATALOGUE} == set(LAYERS)
    for t in CATALOGUE:
        assert t.doc and t.reaction
        # a type the catalogue calls detectable says how soon
        assert (t.detect_within_s is not None) == t.detectable, t.key


def test_text_and_mapping_forms_give_one_record_with_defaults_filled_in():
    a = parse_fault("can.frame_loss bus=LF p=0.3 at=4 for=1")
    b = parse_fault({"type": "can.frame_loss", "bus": "LF", "p": 0.3, "at": 4, "for": 1})
    assert a == b
    assert (a.type, a.target, a.at_s, a.for_s, a.p) == ("can.frame_loss", "LF", 4.0, 1.0, 0.3)
    assert dict(a.params) == {"burst": 1, "direction": "both"}
    assert parse_fault(a.text()) == a


@pytest.mark.parametrize("t", CATALOGUE, ids=lambda t: t.key)
def test_every_type_round_trips_through_its_text_form(t):
    item = {"type": t.key, "at": 1.5, "for": 0.5}
    if t.target != "none":
        from faults.catalogue import TARGETS
        item[t.target] = (TARGETS[t.target] or ("lpc-locomotion" if t.target == "process"
                                                 else "lpc-npc" if t.target == "host_pair"
                                                 else "controller",))[0]
    s = parse_fault(item)
    assert parse_fault(s.text()) == s
    assert s.active(1.5) and s.active(1.99) and not s.active(2.0) and not s.active(1.49)


@pytest.mark.parametrize("text, words", [
    ("can.frame_los bus=LF at=1", ["can.frame_los", "valid types", "can.frame_loss"]),
    ("can.frame_loss bus=LX at=1", ["'LX'", "LF, RF, LH, RH"]),
    ("drive.torque_loss joint=LF_XYZ at=1", ["'LF_XYZ'", "LF_HAA"]),
    ("can.frame_loss bus=LF at=1 probability=0.3", ["'probability'", "valid keys", "p,"]),
    ("can.frame_loss bus=LF at=1 p=1.5", ["p=1.5", "<= 1"]),
    ("can.frame_loss bus=LF", ["at=SECONDS", "first_stall"]),
    ("can.frame_loss bus=LF at=1 event=first_stall", ["both"]),
    ("can.frame_loss bus=LF event=first_bump", ["first_bump", "first_stall"]),
    ("can.bus_off bus=LF at=1 p=0.5", ["takes no p="]),
    ("can.frame_loss bus=LF at=1 direction=sideways", ["sideways", "to_drives"]),
    ("can.bus_off at=1", ["bus= is missing"]),
    ("can.frame_loss bus=LF at=-1", ["at=-1", ">= 0"]),
    ("can.frame_loss LF at=1", ["'LF' is not key=value"]),
    ("network.partition host_pair=lpc at=1", ["two hosts"]),
])
def test_bad_faults_are_refused_naming_the_value_and_the_valid_choices(text, words):
    with pytest.raises(ConfigError) as e:
        parse_fault(text)
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_a_fault_after_the_mission_ends_is_refused():
    with pytest.raises(ConfigError, match=r"at=12 s is outside the mission.*duration_s=10"):
        with_faults(load_mission("stand"), ["can.bus_off bus=LF at=12"])
    ok = with_faults(load_mission("stand"), ["can.bus_off bus=LF at=9.5"])
    assert ok.faults[0].at_s == 9.5


def test_process_targets_are_the_missions_processes_and_restart_needs_a_restartable_one():
    cfg = with_faults(load_mission("stand"), ["process.kill process=lpc-nope at=2"])
    with pytest.raises(ConfigError, match=r"'lpc-nope' does not exist.*lpc-locomotion"):
        check_faults(cfg)
    cfg = with_faults(load_mission("stand"), ["process.kill process=lpc-locomotion at=2",
                                              "network.partition host_pair=lpc-xpc at=2"])
    with pytest.raises(ConfigError, match=r"host 'xpc'.*lpc"):
        check_faults(cfg)
    cfg = with_faults(load_mission("stand"), ["process.kill process=world-plant at=2"])
    cfg = dataclasses.replace(cfg, supervision=dataclasses.replace(cfg.supervision,
                                                                   policy="restart"))
    with pytest.raises(ConfigError, match=r"'world-plant' cannot be restarted"):
        check_faults(cfg)


def test_a_mission_files_faults_list_parses_and_writes_back(tmp_path):
    f = tmp_path / "m.yaml"
    f.write_text("name: m\nduration_s: 3\nfaults:\n"
                 "  - can.frame_loss bus=LF p=0.3 at=1 for=0.5\n"
                 "  - {type: sensor.imu_freeze, imu: imu, at: 2, for: 0.2}\n")
    cfg = load_mission(f)
    assert [s.type for s in cfg.faults] == ["can.frame_loss", "sensor.imu_freeze"]
    written = to_dict(cfg)["faults"]
    assert parse_faults(written) == cfg.faults
    f.write_text("name: m\nduration_s: 3\nfaults:\n  - can.frame_loss bus=XX at=1\n")
    with pytest.raises(ConfigError, match=r"\$\.faults\[0\].*'XX'"):
        load_mission(f)
    f.write_text("name: m\nfaults: can.frame_loss\n")
    with pytest.raises(ConfigError, match="expected a list"):
        load_mission(f)


def test_the_cli_lists_every_type_and_refuses_a_bad_fault_before_starting(tmp_path):
    r = CliRunner().invoke(app, ["faults"])
    assert r.exit_code == 0
    for t in CATALOGUE:
        assert t.key in r.output
    r = CliRunner().invoke(app, ["run", "stand", "--quiet", "--no-dashboard", "--out",
                                 str(tmp_path), "--fault", "can.frame_loss bus=LX at=1"])
    assert r.exit_code == 2
    assert not any(tmp_path.iterdir())  # nothing started: no run folder


def test_specs_are_frozen_hashable_records():
    s = parse_fault("env.push base=base at=2")
    assert isinstance(s, FaultSpec) and hash(s) == hash(parse_fault(s.text()))
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.at_s = 3.0  # type: ignore[misc]
    assert set(BY_KEY) == {t.key for t in CATALOGUE}


def test_a_launched_run_with_faults_is_refused_before_anything_starts(tmp_path):
    """No process injects a fault yet: the CLI says so and starts nothing, instead of
    running the mission as if no fault had been asked for."""
    out = tmp_path / "runs"
    r = CliRunner().invoke(app, ["run", "stand", "--out", str(out), "--quiet",
                                 "--fault", "can.frame_loss bus=LF p=0.3 at=4 for=1"])
    assert r.exit_code == 2, r.output
    said = " ".join(r.output.split())
    assert "does not inject faults" in said and "mission.harness" in said
    assert not out.exists() or not any(out.iterdir())
