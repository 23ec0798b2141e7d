"""DriveGroup: the four buses' drives stepped as one SEA bank and one wheel bank.

The drives process steps them that way (one bank call per tick instead of eight);
each drive's arithmetic must be what its bus's own banks compute, bit for bit, and
faults stay per drive.
"""

from __future__ import annotations

import numpy as np
import pytest

from actuator_emulator.bus_core import BusEmulator, DriveGroup
from actuator_emulator.drives import DriveState, ErrorCode
from actuator_emulator.protocol.codec import BUS_NAMES, CanCodec
from controller.drive_master import DriveMaster
from robot_model.robot import load_description

CODEC = CanCodec()
TICK = 0.0025


def _cores(seed: int = 0) -> list[BusEmulator]:
    d = load_description()
    return [BusEmulator(b, CODEC, d.position_lower[4 * i:4 * i + 4],
                        d.position_upper[4 * i:4 * i + 4], np.random.default_rng(seed + i), TICK)
            for i, b in enumerate(BUS_NAMES)]


def _bring_up(master: DriveMaster, cores: list[BusEmulator], q: np.ndarray,
              polls: int = 5) -> None:
    """Bring-up polls; beyond the 5 it takes, the master re-sends OPERATE (as a master
    does whose STATE answers are late) and polls again."""
    z = np.zeros(16)
    for k in range(polls):
        if k >= 5:
            for b, c in zip(BUS_NAMES, cores, strict=True):
                for m in master.command_frames(b, 255, "FREEZE", q, z, z, z, z, 0.0, "OPERATE"):
                    c.on_frame(m)
                c.apply_control_words_now()
                for m in c.state_frames(255, 0.0):
                    master.on_frame(b, m)
            continue
        for b, c in zip(BUS_NAMES, cores, strict=True):
            for m in master.command_frames(b, 255, "FREEZE", q, z, z, z, z, 0.0):
                c.on_frame(m)
            c.apply_control_words_now()
            for m in c.state_frames(255, 0.0):
                master.on_frame(b, m)
    assert all(c.all_operational() for c in cores)


def _run(grouped: bool, ticks: int, fault_at: int | None = None,
         resend_at: int | None = None, polls: int = 5) -> tuple[list, list, list]:
    """Outputs (16,) x 3 and STATE frame payloads per tick, random commands and joints;
    at tick ``resend_at`` every bus answers a re-sent SYNC after the integration."""
    rng = np.random.default_rng(7)
    q0 = np.asarray(load_description().q_stand_joints, float)
    cores = _cores()
    group = DriveGroup(cores) if grouped else None
    if group is not None:
        group.prepare(q0)
    else:
        for i, c in enumerate(cores):
            c.prepare(q0[4 * i:4 * i + 4])
    master = DriveMaster(CODEC)
    _bring_up(master, cores, q0, polls)
    outs, frames = [], []
    for k in range(ticks):
        t = k * TICK
        cmd = (q0 + 0.05 * rng.standard_normal(16), rng.normal(0, 1, 16), rng.normal(0, 20, 16),
               rng.uniform(0, 300, 16), rng.uniform(0, 8, 16))
        for b, c in zip(BUS_NAMES, cores, strict=True):
            if rng.random() < 0.05:
                continue  # a lost COMMAND_FD: that bus's drives get none this tick
            for m in master.command_frames(b, (k - 1) & 0xFF, "JOINT_PD", *cmd, t):
                c.on_frame(m)
        q = q0 + 0.02 * rng.standard_normal(16)
        dq = rng.normal(0, 2, 16)
        if k == fault_at:  # over-temperature on RF_KFE only
            sea = group.sea if group is not None else cores[1].sea
            mask = np.zeros(sea.n, bool)
            mask[5 if group is not None else 2] = True
            sea.fw._fault(mask, ErrorCode.OVER_TEMPERATURE, t)
        if group is not None:
            group.begin_tick(t, q, dq, (k - 1) & 0xFF)
            fr = [c.state_frames(k & 0xFF, t) for c in cores]
            o = group.finish_tick()
            res = (o.q_des, o.dq_des, o.tau_ff)
        else:
            for i, c in enumerate(cores):
                c.begin_tick(t, q[4 * i:4 * i + 4], dq[4 * i:4 * i + 4], (k - 1) & 0xFF)
            fr = [c.state_frames(k & 0xFF, t) for c in cores]
            parts = [c.finish_tick() for c in cores]
            res = tuple(np.concatenate([getattr(p, f) for p in parts])
                        for f in ("q_des", "dq_des", "tau_ff"))
        outs.append(np.concatenate(res))
        frames.append([bytes(m.data) for f in fr for m in f])
        if k == resend_at:
            again = [bytes(m.data) for c in cores for m in c.state_frames(k & 0xFF, t)]
            assert again == frames[-1], "a re-sent SYNC must report the tick's sample"
    return outs, frames, cores


@pytest.mark.parametrize("fault_at", [None, 40])
def test_group_is_bitwise_the_per_bus_banks(fault_at: int | None) -> None:
    a_out, a_frames, a_cores = _run(False, 120, fault_at)
    b_out, b_frames, b_cores = _run(True, 120, fault_at)
    for k, (x, y) in enumerate(zip(a_out, b_out, strict=True)):
        assert np.array_equal(x, y), f"outputs differ at tick {k}"
    assert a_frames == b_frames
    for a, b in zip(a_cores, b_cores, strict=True):
        assert a.health() == b.health()
        assert a.counters == b.counters


def test_a_fault_stays_with_its_drive() -> None:
    _, _, cores = _run(True, 60, fault_at=40)
    health = {k: v for c in cores for k, v in c.health().items()}
    assert health["RF_KFE"]["state"] == DriveState.FAULT.name
    assert "OVER_TEMPERATURE" in health["RF_KFE"]["errors"]
    others = [v["state"] for k, v in health.items() if k != "RF_KFE"]
    assert others == [DriveState.OPERATIONAL.name] * 15
    master = DriveMaster(CODEC)
    for b, c in zip(BUS_NAMES, cores, strict=True):
        for m in c.state_frames(60, 0.15):
            master.on_frame(b, m)
    s = master.summary()["drives"]
    assert s["RF_KFE"]["state"] == "FAULT" and s["RF_KFE"]["errors"] == ["over_temperature"]
    assert s["LF_KFE"]["state"] == "OPERATION_ENABLED"


def test_grouped_cores_refuse_their_own_step() -> None:
    cores = _cores()
    DriveGroup(cores)
    with pytest.raises(RuntimeError, match="DriveGroup"):
        cores[0].begin_tick(0.0, np.zeros(4), np.zeros(4), None)
    with pytest.raises(RuntimeError, match="already"):
        DriveGroup(cores)


@pytest.mark.parametrize("grouped", [False, True])
def test_a_resent_sync_changes_nothing(grouped: bool) -> None:
    """STATE answered twice for one tick (the master re-sends SYNC when its STATE is
    late, which depends on the machine's load): the same bytes, and every later tick as
    without it (the encoders' noise is drawn once per sample, not once per answer)."""
    a_out, a_frames, _ = _run(grouped, 60)
    b_out, b_frames, _ = _run(grouped, 60, resend_at=20)
    assert a_frames == b_frames
    for x, y in zip(a_out, b_out, strict=True):
        assert np.array_equal(x, y)


def test_bring_up_polls_do_not_shift_the_run() -> None:
    """How often the master polls at bring-up is timing (it polls until all drives are
    up): 5 or 9 polls, the same frames and outputs from tick 0 on."""
    a_out, a_frames, _ = _run(True, 40, polls=5)
    b_out, b_frames, _ = _run(True, 40, polls=9)
    assert a_frames == b_frames
    for x, y in zip(a_out, b_out, strict=True):
        assert np.array_equal(x, y)
