"""SEA <-> plant coupling at a 2.5 ms exchange: passivity and holding against gravity."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from actuator_emulator.drives import ControlWord, DriveCommand, Mode, SeaDriveBank, SeaParams

TICK, DT, SUB = 0.0025, 0.0005, 5
MASS, LEN = 2.0, 0.3
XML = """<mujoco><option timestep="0.0005" gravity="0 0 {g}"/>
<worldbody><body name="link"><joint name="j" type="hinge" axis="0 1 0" damping="0"/>
<geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.01" mass="0"/>
<body pos="0.3 0 0"><inertial pos="0 0 0" mass="2" diaginertia="1e-4 1e-4 1e-4"/></body>
</body></worldbody><actuator><motor joint="j"/></actuator></mujoco>"""
INERTIA = MASS * LEN ** 2 + 1e-4


def _run(bank, seconds, gravity, q0, command=None, naive=False):
    """Exchange every 2.5 ms; the plant's PD rule at each 0.5 ms substep. Returns the
    per-tick (q, dq) history (ticks, 2) and energy history (ticks,) (no gravity term)."""
    m = mujoco.MjModel.from_xml_string(XML.format(g=-9.81 if gravity else 0.0))
    d = mujoco.MjData(m)
    d.qpos[0] = q0
    hist, energy = [], []
    for k in range(int(round(seconds / TICK))):
        q, dq = d.qpos[:1].copy(), d.qvel[:1].copy()
        out = bank.tick(k * TICK, q, dq, command)
        if naive:
            out = out.as_torque(q, dq)
        for _ in range(SUB):
            d.ctrl[0] = out.torque(d.qpos[:1], d.qvel[:1])[0]
            mujoco.mj_step(m, d)
        hist.append((d.qpos[0], d.qvel[0]))
        energy.append(0.5 * INERTIA * d.qvel[0] ** 2 + bank.energy_j(d.qpos[:1])[0])
    return np.array(hist), np.array(energy)


def _lossless() -> SeaParams:
    return SeaParams(coulomb_friction_nm=0.0, viscous_friction_nms_per_rad=0.0,
                     spring_damping_nms_per_rad=0.0)


def _e0(q0):
    return 0.5 * _lossless().spring_stiffness_nm_per_rad * q0 ** 2


def test_passive_spring_link_does_not_gain_energy():
    q0 = 0.01  # 30 Nm initial spring torque (inside the 80 Nm limit)
    # (1) Motor side free (DISABLED drive: zero current): link-spring-rotor two-mass chain.
    _, e_free = _run(SeaDriveBank(1, _lossless()), 2.0, False, q0)
    # (2) Naive exchange: the spring torque at tick start held over the tick.
    _, e_naive = _run(SeaDriveBank(1, _lossless()), 2.0, False, q0, naive=True)
    e0 = _e0(q0)
    drift_free = e_free[-1] / e0 - 1
    drift_naive = e_naive[-1] / e0 - 1
    print(f"energy drift after 2 s: impedance {drift_free:+.3e} (max over run "
          f"{e_free.max() / e0 - 1:+.3e}), naive constant torque {drift_naive:+.3e}")
    assert e_free[-1] <= e0 * (1 + 1e-3)
    assert e_naive[-1] > e0 * 2  # the naive exchange pumps energy: the test can fail


def test_passive_spring_with_motor_held_is_exact_spring():
    # Motor end held (theta = 0, dtheta = 0): the plant integrates a plain passive spring.
    b = SeaDriveBank(1, _lossless())
    q0 = 0.01
    m = mujoco.MjModel.from_xml_string(XML.format(g=0.0))
    d = mujoco.MjData(m)
    d.qpos[0] = q0
    e = []
    for _ in range(int(2.0 / TICK)):
        out = b.tick(0.0, d.qpos[:1].copy(), d.qvel[:1].copy())  # DISABLED bank ...
        out = type(out)(np.zeros(1), np.zeros(1), np.zeros(1), out.kp, out.kd)  # ... held
        for _ in range(SUB):
            d.ctrl[0] = out.torque(d.qpos[:1], d.qvel[:1])[0]
            mujoco.mj_step(m, d)
        e.append(0.5 * INERTIA * d.qvel[0] ** 2 + 0.5 * out.kp[0] * d.qpos[0] ** 2)
    drift = e[-1] / _e0(q0) - 1
    print(f"held motor end: energy drift after 2 s {drift:+.3e}")
    assert e[-1] <= _e0(q0) * (1 + 1e-3)


def test_joint_pd_holds_leg_against_gravity_without_limit_cycle():
    q_des = 0.5
    # Gravity torque about +y at angle q is +m g l cos q; feed-forward cancels it at q_des.
    tau_g = -MASS * 9.81 * LEN * math.cos(q_des)
    b = SeaDriveBank(1, SeaParams())
    z = np.zeros(1)
    b.tick(0.0, z, z, None, np.array([ControlWord.ENABLE]))
    b.tick(0.0, z, z, None, np.array([ControlWord.OPERATE]))
    cmd = DriveCommand.make(1, Mode.JOINT_PD, q_des=q_des, tau_ff=tau_g, kp=150.0, kd=4.0)
    hist, _ = _run(b, 1.5, True, 0.0, cmd)
    last = hist[-int(0.5 / TICK):]
    err = np.abs(last[:, 0] - q_des).max()
    vel = np.abs(last[:, 1]).max()
    print(f"hold: max |q - q_des| over 1.0-1.5 s {err:.2e} rad, max |dq| {vel:.2e} rad/s")
    assert err < 2e-3
    assert vel < 1e-2
