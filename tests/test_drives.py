"""Emulated drives: torque tracking/bandwidth, limits, state machine, watchdog, faults."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from actuator_emulator.drives import (
    ControlWord,
    DriveCommand,
    DriveState,
    ErrorCode,
    FirmwareParams,
    Mode,
    SeaDriveBank,
    SeaParams,
    ThermalParams,
    WheelDriveBank,
    WheelDriveParams,
)
from rwlink.errors import ConfigError

W = ControlWord
TICK = 0.0025


def _operational(bank, t=0.0, mode=Mode.TORQUE):
    n = bank.n
    z = np.zeros(n)
    bank.tick(t, z, z, DriveCommand.make(n, mode), np.full(n, W.ENABLE))
    bank.tick(t, z, z, DriveCommand.make(n, mode), np.full(n, W.OPERATE))
    assert (bank.status.state == DriveState.OPERATIONAL).all()


def _clamped_torque_trace(p: SeaParams, tau_cmd: np.ndarray) -> np.ndarray:
    """Spring torque (Nm) at each drive substep for a torque command per substep, joint
    clamped (q = dq = 0); the bank ticks at the substep rate to sample every substep."""
    h = p.substep_s
    b = SeaDriveBank(1, p, tick_s=h)
    _operational(b)
    z = np.zeros(1)
    out = np.empty(len(tau_cmd))
    for i, tc in enumerate(tau_cmd):
        b.tick(i * h, z, z, DriveCommand.make(1, Mode.TORQUE, tau_ff=tc))
        out[i] = b.status.joint_torque_nm[0]
    return out


def test_params_validate_and_derive_gains():
    p = SeaParams()
    assert p.reflected_inertia_kgm2 == pytest.approx(4e-5 * 50 ** 2)
    # Closed-loop natural frequency from the gains reproduces the design.
    wn = math.sqrt(p.spring_stiffness_nm_per_rad * (1 + p.torque_loop_kp) / p.reflected_inertia_kgm2)
    assert wn == pytest.approx(p.natural_frequency_radps)
    c = p.torque_loop_kd_nms_per_rad + p.spring_damping_nms_per_rad * (1 + p.torque_loop_kp)
    assert c / (2 * wn * p.reflected_inertia_kgm2) == pytest.approx(p.damping_ratio)
    with pytest.raises(ConfigError, match="torque_loop_rate_hz"):
        SeaParams(torque_loop_rate_hz=2000.0)
    with pytest.raises(ConfigError, match="spring_stiffness"):
        SeaParams(spring_stiffness_nm_per_rad=-1.0)
    with pytest.raises(ConfigError):
        WheelDriveParams(speed_limit_radps=30.0)  # < 4 m/s at 0.10 m
    with pytest.raises(ConfigError):
        FirmwareParams(safe_reaction="freeze")
    with pytest.raises(ConfigError):
        ThermalParams(reset_temperature_c=200.0)


def test_torque_step_rise_time_matches_bandwidth():
    p = SeaParams()
    tau = _clamped_torque_trace(p, np.full(400, 20.0))
    h = p.substep_s
    t10 = np.argmax(tau >= 2.0) * h
    t90 = np.argmax(tau >= 18.0) * h
    rise = t90 - t10
    expected = 0.35 / p.torque_bandwidth_hz  # first-order-like rule of thumb
    print(f"10-90 % rise time {rise * 1e3:.2f} ms, 0.35/f_bw = {expected * 1e3:.2f} ms")
    assert rise == pytest.approx(expected, rel=0.2)
    assert tau[-1] == pytest.approx(20.0, abs=0.05)
    assert tau.max() <= 20.0 + 1e-6  # critically damped: no overshoot


def test_torque_bandwidth_at_least_70_hz():
    p = SeaParams()
    h = p.substep_s
    amp = 5.0
    gains = {}
    for f in (40.0, 60.0, 70.0, 80.0, 90.0, 110.0, 140.0):
        n = int(round((12 / f) / h))
        t = np.arange(n) * h
        cmd = 20.0 + amp * np.sin(2 * np.pi * f * t)  # biased: friction never reverses
        # Measured torque at the end of substep i belongs to time t + h.
        y = _clamped_torque_trace(p, cmd)[n // 2:]
        ts = t[n // 2:] + h
        basis = np.column_stack([np.sin(2 * np.pi * f * ts), np.cos(2 * np.pi * f * ts),
                                 np.ones_like(ts)])
        coef = np.linalg.lstsq(basis, y, rcond=None)[0]
        gains[f] = math.hypot(coef[0], coef[1]) / amp
    fs = np.array(sorted(gains))
    g = np.array([gains[f] for f in fs])
    below = np.nonzero(g < 1 / math.sqrt(2))[0][0]
    f3 = np.interp(1 / math.sqrt(2), g[below - 1:below + 1][::-1], fs[below - 1:below + 1][::-1])
    print(f"gains {dict(zip(fs.tolist(), np.round(g, 3).tolist(), strict=True))}; "
          f"-3 dB bandwidth {f3:.1f} Hz")
    assert f3 >= 70.0
    assert f3 == pytest.approx(p.torque_bandwidth_hz, rel=0.2)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([Mode.TORQUE, Mode.JOINT_PD, Mode.FREEZE]),
                          st.floats(-500, 500), st.floats(-3, 3), st.floats(0, 2000),
                          st.floats(0, 50), st.integers(1, 12)), min_size=1, max_size=6))
def test_sea_torque_never_exceeds_limit(cmds):
    p = SeaParams()
    b = SeaDriveBank(1, p)
    _operational(b)
    z = np.zeros(1)
    t = 0.0
    for mode, tau, qd, kp, kd, ticks in cmds:
        c = DriveCommand.make(1, mode, tau_ff=tau, q_des=qd, kp=kp, kd=kd)
        for _ in range(ticks):
            out = b.tick(t, z, z, c)
            t += TICK
            assert abs(b.status.joint_torque_nm[0]) <= p.torque_limit_nm
            assert abs(out.torque(z, z)[0]) <= p.torque_limit_nm


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([Mode.TORQUE, Mode.JOINT_PD, Mode.VELOCITY]),
                          st.floats(-500, 500), st.floats(-100, 100), st.floats(0, 2000),
                          st.floats(-60, 60), st.integers(1, 8)), min_size=1, max_size=6))
def test_wheel_torque_never_exceeds_limit(cmds):
    p = WheelDriveParams()
    b = WheelDriveBank(1, p)
    _operational(b)
    t = 0.0
    for mode, tau, dqd, kp, dq, ticks in cmds:
        c = DriveCommand.make(1, mode, tau_ff=tau, dq_des=dqd, kp=kp, kd=1.0)
        for _ in range(ticks):
            out = b.tick(t, np.zeros(1), np.array([dq]), c)
            t += TICK
            assert abs(out.tau_ff[0]) <= p.torque_limit_nm
            assert abs(b.status.joint_torque_nm[0]) <= p.torque_limit_nm


def _spin_up(bank, inertia, cmd, seconds):
    """Free inertia (kg m^2) driven by the bank through the plant rule at 0.5 ms substeps."""
    q = np.zeros(bank.n)
    dq = np.zeros(bank.n)
    vmax = 0.0
    for k in range(int(seconds / TICK)):
        out = bank.tick(k * TICK, q, dq, cmd)
        for _ in range(5):
            dq = dq + 0.0005 * out.torque(q, dq) / inertia
            q = q + 0.0005 * dq
            vmax = max(vmax, float(np.abs(dq).max()))
    return vmax, dq


def test_speed_limits_respected():
    sea = SeaDriveBank(1)
    _operational(sea)
    # 80 Nm on 0.2 kg m^2 (400 rad/s^2, harsher than any loaded leg joint): the drive sees
    # dq once per 2.5 ms tick and the spring unwinds in ~1/f_bw, so a small overshoot
    # (~1 rad/s) past the limit remains; it is braked back, never driven further.
    vmax, dq = _spin_up(sea, 0.2, DriveCommand.make(1, Mode.TORQUE, tau_ff=80.0), 0.5)
    print(f"SEA peak speed {vmax:.3f} rad/s, final {dq[0]:.3f} (limit 7.5)")
    assert vmax <= 7.5 * 1.15
    assert abs(dq[0]) <= 7.5 * 1.02
    wheel = WheelDriveBank(1)
    _operational(wheel)
    vmax, _ = _spin_up(wheel, 0.02, DriveCommand.make(1, Mode.TORQUE, tau_ff=-32.0), 0.5)
    print(f"wheel peak speed {vmax:.3f} rad/s (limit 50)")
    assert vmax <= 50.0 * 1.02
    wheel2 = WheelDriveBank(1)
    _operational(wheel2, mode=Mode.VELOCITY)
    _, dq = _spin_up(wheel2, 0.0137, DriveCommand.make(1, Mode.VELOCITY, dq_des=20.0), 0.5)
    # P-only velocity loop: steady droop = friction / kv = (0.3 + 0.02 * 20) / 1.29 = 0.54 rad/s.
    assert dq[0] == pytest.approx(20.0 - 0.7 / 1.29, abs=0.1)


def test_state_machine_transitions_and_refusals():
    b = SeaDriveBank(1)
    z = np.zeros(1)

    def word(w):
        b.tick(0.0, z, z, DriveCommand.make(1, Mode.TORQUE), np.array([w]))
        return DriveState(b.status.state[0]), bool(b.status.refused[0])

    assert word(W.OPERATE) == (DriveState.DISABLED, True)        # must ENABLE first
    assert word(W.FAULT_RESET) == (DriveState.DISABLED, True)    # no fault to reset
    assert word(99) == (DriveState.DISABLED, True)               # unknown word
    assert word(W.ENABLE) == (DriveState.READY, False)
    assert word(W.FAULT_RESET) == (DriveState.READY, True)
    assert word(W.OPERATE) == (DriveState.OPERATIONAL, False)
    assert word(W.OPERATE) == (DriveState.OPERATIONAL, False)    # idempotent
    assert word(W.ENABLE) == (DriveState.READY, False)
    assert word(W.OPERATE) == (DriveState.OPERATIONAL, False)
    assert word(W.SHUTDOWN) == (DriveState.DISABLED, False)
    # Vectorized: each drive gets its own word.
    b4 = SeaDriveBank(4)
    b4.tick(0.0, np.zeros(4), np.zeros(4), None, np.array([W.ENABLE, W.OPERATE, W.NONE, -3]))
    assert b4.status.state.tolist() == [DriveState.READY, DriveState.DISABLED,
                                        DriveState.DISABLED, DriveState.DISABLED]
    assert b4.status.refused.tolist() == [False, True, False, True]


def test_unsupported_mode_is_not_a_valid_command():
    b = SeaDriveBank(1, firmware=FirmwareParams(command_timeout_s=0.01))
    _operational(b)
    z = np.zeros(1)
    for k in range(10):
        b.tick(k * TICK, z, z, DriveCommand.make(1, Mode.VELOCITY, dq_des=1.0))
    assert b.status.has(ErrorCode.COMMAND_TIMEOUT)[0]


@pytest.mark.parametrize("bank_cls", [SeaDriveBank, WheelDriveBank])
def test_watchdog_reaches_safe_reaction_within_timeout_plus_tick(bank_cls):
    fp = FirmwareParams(command_timeout_s=0.020)
    b = bank_cls(4, firmware=fp)
    _operational(b)
    z = np.zeros(4)
    t_last = None
    t_fault = None
    for k in range(40):
        t = k * TICK
        cmd = DriveCommand.make(4, Mode.JOINT_PD, q_des=0.1, kp=100.0, kd=2.0) if k < 10 else None
        if k < 10:
            t_last = t
        b.tick(t, z, z, cmd)
        if t_fault is None and (b.status.state == DriveState.FAULT).all():
            t_fault = t
    assert t_fault is not None
    assert b.status.has(ErrorCode.COMMAND_TIMEOUT).all()
    print(f"{bank_cls.__name__}: timeout reaction after {(t_fault - t_last) * 1e3:.1f} ms")
    assert fp.command_timeout_s < t_fault - t_last <= fp.command_timeout_s + TICK + 1e-12
    # The safe reaction (FREEZE) holds the position at entry (0), not the old q_des.
    out = b.tick(40 * TICK, np.full(4, 0.05), z, None)
    assert (out.torque(np.full(4, 0.05), z) <= 0.0).all() or bank_cls is WheelDriveBank


def _fault_and_reset(b, code, t):
    assert b.status.has(code).all() and (b.status.state == DriveState.FAULT).all()
    z = np.zeros(b.n)
    b.tick(t, z, z, DriveCommand.make(b.n, Mode.TORQUE), np.full(b.n, W.FAULT_RESET))
    assert (b.status.state == DriveState.DISABLED).all() and not b.status.refused.any()
    assert (b.status.errors == 0).all()


def test_over_current_from_sustained_saturation():
    b = SeaDriveBank(1, firmware=FirmwareParams(over_current_time_s=0.05))
    _operational(b)
    c = DriveCommand.make(1, Mode.TORQUE, tau_ff=0.0)
    t = 0.0
    w = 2 * np.pi * 50.0
    while not b.status.has(ErrorCode.OVER_CURRENT)[0]:
        # Shake the joint at 50 Hz: the motor side cannot follow at the current limit.
        b.tick(t, np.array([0.3 * np.sin(w * t)]), np.array([0.3 * w * np.cos(w * t)]), c)
        t += TICK
        assert t < 0.2
    _fault_and_reset(b, ErrorCode.OVER_CURRENT, t)


def test_over_temperature_and_reset_refused_while_hot():
    th = ThermalParams(thermal_capacitance_j_per_k=0.5, temperature_limit_c=30.0,
                       reset_temperature_c=28.0)
    b = SeaDriveBank(1, SeaParams(thermal=th))
    _operational(b)
    z = np.zeros(1)
    t = 0.0
    while not b.status.has(ErrorCode.OVER_TEMPERATURE)[0]:
        b.tick(t, z, z, DriveCommand.make(1, Mode.TORQUE, tau_ff=60.0))
        t += TICK
        assert t < 5.0
    b.tick(t, z, z, None, np.array([W.FAULT_RESET]))
    assert b.status.refused[0] and b.status.state[0] == DriveState.FAULT  # still hot
    for _ in range(2000):  # FREEZE at q = 0 with the spring unloading: it cools
        t += TICK
        b.tick(t, z, z, None)
        if b.status.temperature_c[0] < 28.0:
            break
    _fault_and_reset(b, ErrorCode.OVER_TEMPERATURE, t)


def test_position_limit_and_bus_error():
    b = SeaDriveBank(2, q_min_rad=np.array([-1.0, -1.0]), q_max_rad=np.array([0.5, 0.5]))
    _operational(b)
    c = DriveCommand.make(2, Mode.TORQUE)
    b.tick(0.0, np.array([0.6, 0.6]), np.array([0.1, 0.1]), c)
    _fault_and_reset(b, ErrorCode.POSITION_LIMIT, 0.0)
    _operational(b)
    b.tick(0.0, np.array([0.6, 0.6]), np.array([-0.1, 0.0]), c)  # moving back in / at rest
    assert (b.status.state == DriveState.OPERATIONAL).all()
    b.tick(0.0, np.zeros(2), np.zeros(2), c, bus_error=np.array([True, True]))
    _fault_and_reset(b, ErrorCode.BUS_ERROR, 0.0)


def test_disable_gives_zero_torque():
    for bank in (SeaDriveBank(4), WheelDriveBank(4)):
        z = np.zeros(4)
        for k in range(20):  # DISABLED state (never enabled)
            out = bank.tick(k * TICK, z, z, DriveCommand.make(4, Mode.TORQUE, tau_ff=50.0))
            assert (bank.status.current_a == 0).all()
            assert np.abs(out.torque(z, z)).max() == 0.0
        _operational(bank)
        for k in range(20):  # DISABLE mode while OPERATIONAL
            out = bank.tick(k * TICK, z, z, DriveCommand.make(4, Mode.DISABLE, tau_ff=50.0))
            assert (bank.status.current_a == 0).all()
            assert np.abs(out.torque(z, z)).max() < 1e-9


def test_begin_then_finish_is_one_tick():
    """The node samples STATE between begin() and finish(); together they are tick()."""
    import numpy as _np

    from actuator_emulator.drives import ControlWord, DriveCommand, Mode, SeaDriveBank

    a, b = SeaDriveBank(3, q0_rad=_np.zeros(3)), SeaDriveBank(3, q0_rad=_np.zeros(3))
    z = _np.zeros(3)
    for w in (ControlWord.ENABLE, ControlWord.OPERATE):
        for bank in (a, b):
            bank.tick(0.0, z, z, DriveCommand.make(3, Mode.FREEZE), _np.full(3, int(w)))
    cmd = DriveCommand.make(3, Mode.TORQUE, tau_ff=[5.0, -20.0, 60.0])
    for k in range(40):
        t, q, dq = 0.0025 * k, _np.full(3, 0.01 * k), _np.full(3, 0.4)
        out_a = a.tick(t, q, dq, cmd)
        b.begin(t, q, dq, cmd)
        out_b = b.finish()
        for f in ("q_des", "dq_des", "tau_ff", "kp", "kd"):
            assert _np.array_equal(getattr(out_a, f), getattr(out_b, f))
        assert _np.array_equal(a.status.joint_torque_nm, b.status.joint_torque_nm)
    with pytest.raises(RuntimeError):
        b.finish()
