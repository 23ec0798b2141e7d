"""Impedance controller: weight feed-forward statics, Jacobian, symmetry, closed-loop standing."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from controller.config import ImpedanceGains
from controller.impedance import G_MPS2, ImpedanceController
from robot_model import LEGS, wheel_contact_from_pose
from robot_model.imu import ImuParams
from robot_model.robot import load_description
from robot_sim.config import PlantConfig
from robot_sim.plant import JointTargets, Plant
from robot_sim.sensors import EncoderParams
from rwlink.errors import ConfigError


@pytest.fixture(scope="module")
def desc():
    return load_description()


@pytest.fixture(scope="module")
def ctrl(desc):
    return ImpedanceController(desc, ImpedanceGains())


def _q_full(model, q_joints):
    q = pin.neutral(model)  # base at the origin, identity orientation
    q[7:] = q_joints
    return q


def _contact_jacobians(ctrl, q):
    """(4, 3, nv) material-point Jacobians at the wheel contact points, as the controller
    builds them (J_v - [c - p]x J_w, LOCAL_WORLD_ALIGNED), plus the contact points (4, 3)."""
    model, data = ctrl.model, ctrl.data
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    Js, cs = [], []
    for i, fid in enumerate(ctrl._frames):
        pose = data.oMf[fid]
        c = wheel_contact_from_pose(pose.translation, pose.rotation,
                                    ctrl.desc.wheel_axes_local[i], ctrl.desc.wheel.radius_m)
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        Js.append(J[:3] - pin.skew(c - pose.translation) @ J[3:])
        cs.append(c)
    return np.array(Js), np.array(cs)


def test_feedforward_is_minus_jt_f(ctrl, desc):
    # tau_ff (joints) = -sum_i J_ci^T f_i with f_i = m g / 4 ez, recomputed here
    q = _q_full(ctrl.model, ctrl.q_ref)
    Js, _ = _contact_jacobians(ctrl, q)
    f = np.array([0.0, 0.0, desc.total_mass_kg * G_MPS2 / 4])
    tau = -sum(J.T @ f for J in Js)[6:]
    np.testing.assert_allclose(ctrl.tau_ff, tau, rtol=0, atol=1e-9)
    assert np.all(ctrl.tau_ff[3::4] == 0.0)  # vertical forces through the wheel centre


def test_feedforward_forces_carry_the_whole_weight(ctrl, desc):
    """Static equilibrium of the floating base: the base rows of g(q) - sum_i J_ci^T f_i.

    g(q) (generalized gravity, base at identity, q = q_ref) has base rows = the weight
    wrench at the base origin; the four contact forces of the feed-forward enter with
    J_ci^T f_i. The vertical (and horizontal) force residual must vanish: the four
    forces carry exactly m g. (The moment residual is not zero in general: equal
    quarters only balance if the CoM lies over the centroid of the contacts.)
    """
    model, data = ctrl.model, ctrl.data
    q = _q_full(model, ctrl.q_ref)
    g = pin.computeGeneralizedGravity(model, data, q)
    mg = desc.total_mass_kg * G_MPS2
    assert g[2] == pytest.approx(mg, rel=1e-9)  # sanity: base z row is the weight
    Js, cs = _contact_jacobians(ctrl, q)
    f = np.array([0.0, 0.0, mg / 4])
    residual = g - sum(J.T @ f for J in Js)
    assert abs(residual[2]) <= 1e-6 * mg
    assert np.abs(residual[:2]).max() <= 1e-6 * mg
    # joint rows: g_j + tau_ff = g_j - sum J^T f -> the legs' own weight is not compensated
    np.testing.assert_allclose(residual[6:], g[6:] + ctrl.tau_ff, atol=1e-9)
    # all four contacts on the plane z = -stand height
    np.testing.assert_allclose(cs[:, 2], -desc.stand_base_height_m, atol=1e-9)


def test_contact_jacobian_matches_finite_differences(ctrl):
    """Material point of each wheel at the contact, fixed in the wheel body, moved by
    pin.integrate along each joint direction (central differences, eps = 1e-6)."""
    model, data = ctrl.model, ctrl.data
    q0 = _q_full(model, ctrl.q_ref)
    rng = np.random.default_rng(11)
    q0 = pin.integrate(model, q0, np.concatenate([np.zeros(6), rng.uniform(-0.1, 0.1, 16)]))
    Js, cs = _contact_jacobians(ctrl, q0)
    pin.framesForwardKinematics(model, data, q0)
    local = [data.oMf[fid].actInv(cs[i]) for i, fid in enumerate(ctrl._frames)]

    def points(q):
        pin.framesForwardKinematics(model, data, q)
        return np.array([data.oMf[fid].act(local[i]) for i, fid in enumerate(ctrl._frames)])

    eps = 1e-6
    J_fd = np.zeros_like(Js)
    for k in range(model.nv):
        dv = np.zeros(model.nv)
        dv[k] = eps
        J_fd[:, :, k] = (points(pin.integrate(model, q0, dv))
                         - points(pin.integrate(model, q0, -dv))) / (2 * eps)
    for i in range(len(LEGS)):
        err = np.linalg.norm(J_fd[i] - Js[i]) / np.linalg.norm(Js[i])
        assert err <= 1e-6, f"{LEGS[i]}: relative Jacobian error {err:.2e}"


def test_feedforward_mirror_symmetry(ctrl):
    t = ctrl.tau_ff.reshape(4, 4)  # LF, RF, LH, RH x HAA, HFE, KFE, WHEEL
    lf, rf, lh, rh = t
    assert abs(lf[0]) > 1.0  # a real HAA torque (wheel outboard of the HAA axis)
    np.testing.assert_allclose(rf[0], -lf[0], rtol=1e-9)
    np.testing.assert_allclose(rf[1:3], lf[1:3], rtol=1e-9)
    np.testing.assert_allclose(lh[1:3], -lf[1:3], rtol=1e-9)
    np.testing.assert_allclose(lh[0], lf[0], rtol=1e-9)
    np.testing.assert_allclose(rh, np.array([rf[0], -rf[1], -rf[2], 0.0]), rtol=1e-9, atol=0)
    assert np.abs(lf[1:3]).max() > 0.1


@pytest.mark.parametrize("name", ["kp_leg_nm_per_rad", "kd_leg_nms_per_rad",
                                  "kp_wheel_nm_per_rad", "kd_wheel_nms_per_rad"])
def test_negative_gain_rejected(name):
    with pytest.raises(ConfigError, match=name):
        ImpedanceGains(**{name: -1.0})


def test_wheel_reference_latched_at_first_step(desc):
    c = ImpedanceController(desc, ImpedanceGains())
    q = np.array(desc.q_stand_joints)
    q[3::4] = (0.1, -2.0, 3.0, 7.0)
    out = c.step(q)
    np.testing.assert_array_equal(out.q_des[3::4], q[3::4])
    q2 = q.copy()
    q2[3::4] += 1.0
    np.testing.assert_array_equal(c.step(q2).q_des[3::4], q[3::4])  # held, not followed
    np.testing.assert_array_equal(out.q_des[[0, 1, 2]], desc.q_stand_joints[[0, 1, 2]])


def test_closed_loop_standing_4s(desc):
    """Ideal sensors; 4 s hold. Measured (seed 0): height RMSE 3.6 mm, drift 0.8 mm,
    max joint error 0.022 rad."""
    cfg = PlantConfig(imu=ImuParams.ideal(), encoders=EncoderParams.ideal())
    plant = Plant(cfg, np.random.default_rng(0))
    c = ImpedanceController(desc, ImpedanceGains())
    h0 = plant.start_height_m
    xy0 = plant.truth().base_pos_m[:2].copy()
    z, falls, jerr = [], 0, 0.0
    for _ in range(int(round(4.0 / cfg.tick_s))):
        o = c.step(plant.sense().joint_pos_rad)
        plant.step(JointTargets(o.q_des, o.dq_des, o.tau_ff, o.kp, o.kd))
        tr = plant.truth()
        z.append(tr.base_pos_m[2])
        falls += plant.fallen(tr)
        jerr = max(jerr, float(np.abs(tr.joint_pos_rad - o.q_des)[np.r_[0:3, 4:7, 8:11, 12:15]]
                               .max()))
    rmse = math.sqrt(np.mean((np.array(z) - h0) ** 2))
    drift = float(np.hypot(*(plant.truth().base_pos_m[:2] - xy0)))
    print(f"standing: height RMSE {rmse * 1e3:.2f} mm, drift {drift * 1e3:.2f} mm, "
          f"max leg joint error {jerr:.4f} rad")
    assert falls == 0
    assert rmse < 0.01
    assert drift < 0.02
    assert jerr < 0.05
    assert plant.truth().wheel_contact.all()
