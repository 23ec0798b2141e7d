"""MuJoCo and Pinocchio models of the wheeled ANYmal agree (they come from one description).

Error measure everywhere: ``||A - B|| <= RTOL * max(1, ||B||)`` (Frobenius / 2-norm), with
``RTOL = 1e-6``; B is the Pinocchio quantity. Quantities compared at N_CONFIGS random
configurations (random base pose, joint angles uniform within limits, wheels in [-pi, pi]).
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from robot_model import (
    LEGS,
    T,
    q_pin_from_mj,
    qpos_mj_from_pin,
    qvel_mj_from_pin,
    v_pin_from_mj,
    wheel_site_name,
)
from robot_model.robot import load_description, pin_model, wheel_contacts_pin
from robot_sim.description import mj_model, wheel_contacts_mj

RTOL = 1e-6
N_CONFIGS = 25
SEED = 20240611


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    """||a - b|| / max(1, ||b||)."""
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / max(1.0, np.linalg.norm(b)))


def full_mass_matrix(mm, md, out: np.ndarray) -> None:
    """Dense MuJoCo mass matrix into ``out`` (nv, nv); MuJoCo 4 takes (m, d, dst), 3.x (m, dst, qM)."""
    try:
        mujoco.mj_fullM(mm, md, out)
    except TypeError:
        mujoco.mj_fullM(mm, out, md.qM)


def random_q(desc, rng: np.random.Generator) -> np.ndarray:
    """Random Pinocchio configuration (23,): base in a 2 m cube, uniform orientation."""
    q = np.empty(desc.nq)
    q[0:3] = rng.uniform(-1.0, 1.0, 3)
    quat = rng.normal(size=4)
    q[3:7] = quat / np.linalg.norm(quat)
    lo = np.where(np.isfinite(desc.position_lower), desc.position_lower, -np.pi)
    hi = np.where(np.isfinite(desc.position_upper), desc.position_upper, np.pi)
    q[7:] = rng.uniform(lo, hi)
    return q


@pytest.fixture(scope="module")
def models():
    desc = load_description()
    pm = pin_model()
    mm = mj_model()
    return desc, pm, pm.createData(), mm, mujoco.MjData(mm)


@pytest.fixture(scope="module")
def errors(models):
    """Max relative error of each compared quantity over the random configurations."""
    desc, pm, pd, mm, md = models
    rng = np.random.default_rng(SEED)
    err: dict[str, float] = {}

    def note(key, a, b):
        err[key] = max(err.get(key, 0.0), rel_err(a, b))

    jacp, jacr = np.zeros((3, mm.nv)), np.zeros((3, mm.nv))
    m_mj = np.zeros((mm.nv, mm.nv))
    for _ in range(N_CONFIGS):
        q = random_q(desc, rng)
        md.qpos[:] = qpos_mj_from_pin(q)
        md.qvel[:] = 0.0
        mujoco.mj_forward(mm, md)
        pin.framesForwardKinematics(pm, pd, q)
        pin.computeJointJacobians(pm, pd, q)
        tq = T(q)

        note("total_mass", np.sum(mm.body_mass), pin.computeTotalMass(pm))
        note("com", md.subtree_com[0], pin.centerOfMass(pm, pd, q))
        for leg in LEGS:
            fid = pm.getFrameId(wheel_site_name(leg))
            site = md.site(wheel_site_name(leg))
            note("wheel_pos", site.xpos, pd.oMf[fid].translation)
            note("wheel_rot", site.xmat.reshape(3, 3), pd.oMf[fid].rotation)
            j_pin = pin.getFrameJacobian(pm, pd, fid, pin.LOCAL_WORLD_ALIGNED)
            mujoco.mj_jacSite(mm, md, jacp, jacr, site.id)
            note("wheel_jacobian", np.vstack([jacp, jacr]) @ tq, j_pin)
        note("contact_points", wheel_contacts_mj(mm, md, desc), wheel_contacts_pin(pm, pd, desc))
        m_pin = pin.crba(pm, pd, q)
        m_pin = np.triu(m_pin) + np.triu(m_pin, 1).T  # crba fills the upper triangle only
        full_mass_matrix(mm, md, m_mj)
        note("mass_matrix", tq.T @ m_mj @ tq, m_pin)
    return err


@pytest.mark.parametrize(
    "key",
    [
        "total_mass",
        "com",
        "wheel_pos",
        "wheel_rot",
        "contact_points",
        "wheel_jacobian",
        "mass_matrix",
    ],
)
def test_mujoco_matches_pinocchio(errors, key):
    assert errors[key] <= RTOL, f"{key}: max relative error {errors[key]:.3e} > {RTOL}"


def test_conventions_round_trip(models):
    desc, *_ = models
    rng = np.random.default_rng(SEED + 1)
    for _ in range(N_CONFIGS):
        q = random_q(desc, rng)
        v = rng.normal(size=desc.nv)
        qpos = qpos_mj_from_pin(q)
        np.testing.assert_array_equal(q_pin_from_mj(qpos), q)
        np.testing.assert_allclose(qpos[3:7], [q[6], q[3], q[4], q[5]])
        qvel = qvel_mj_from_pin(q, v)
        np.testing.assert_allclose(v_pin_from_mj(qpos, qvel), v, rtol=0, atol=1e-12)
        np.testing.assert_allclose(T(q) @ v, qvel, rtol=0, atol=1e-12)


def test_conventions_against_integrators(models):
    """MuJoCo's mj_integratePos(qpos, qvel) and pin.integrate(q, v) move the same way."""
    desc, pm, _, mm, _ = models
    rng = np.random.default_rng(SEED + 2)
    dt = 1e-6
    for _ in range(N_CONFIGS):
        q = random_q(desc, rng)
        v = rng.normal(size=desc.nv)
        qpos = qpos_mj_from_pin(q)
        qpos1 = qpos.copy()
        mujoco.mj_integratePos(mm, qpos1, qvel_mj_from_pin(q, v), dt)
        # finite-difference velocity of MuJoCo's motion, measured in Pinocchio's tangent space
        v_fd = pin.difference(pm, q, q_pin_from_mj(qpos1)) / dt
        assert rel_err(v_fd, v) <= 1e-5
        # and the other way round: Pinocchio's step seen in MuJoCo's velocity convention
        q1 = pin.integrate(pm, q, v * dt)
        qvel_fd = np.zeros(desc.nv)
        mujoco.mj_differentiatePos(mm, qvel_fd, dt, qpos, qpos_mj_from_pin(q1))
        assert rel_err(qvel_fd, qvel_mj_from_pin(q, v)) <= 1e-5
