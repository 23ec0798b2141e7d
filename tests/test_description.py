"""The wheeled ANYmal description: structure, conventions, inertia fix, stance."""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from dataclasses import FrozenInstanceError

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from robot_model import (
    JOINT_NAMES,
    LEGS,
    WheelParams,
    find_anymal_urdf,
    find_inertia_defects,
    inertia_defect,
    load_source_urdf,
    wheel_contact_point,
    wheel_geom_name,
    wheel_site_name,
)
from robot_model import source as source_mod
from robot_model.pinocchio_model import joint_axis_local
from robot_model.robot import load_description, pin_model, wheel_contacts_pin
from robot_sim.description import build_mjspec, mj_model, wheel_contacts_mj
from rwlink.errors import ConfigError, ModelError

log = logging.getLogger(__name__)


@pytest.fixture(scope="module")
def models():
    desc = load_description()
    pm = pin_model()
    mm = mj_model()
    return desc, pm, pm.createData(), mm, mujoco.MjData(mm)


def test_dimensions(models):
    desc, pm, _, mm, _ = models
    assert (desc.nq, desc.nv) == (23, 22)
    assert (pm.nq, pm.nv) == (23, 22)
    assert (mm.nq, mm.nv) == (23, 22)
    assert len(desc.joint_names) == 16


def test_joint_order(models):
    desc, pm, _, mm, _ = models
    expected = [
        f"{leg}_{j}" for leg in ("LF", "RF", "LH", "RH") for j in ("HAA", "HFE", "KFE", "WHEEL")
    ]
    assert list(desc.joint_names) == expected == list(JOINT_NAMES)
    assert list(pm.names)[2:] == expected
    assert mm.joint(0).type == mujoco.mjtJoint.mjJNT_FREE
    for i, name in enumerate(expected):
        j_pin = pm.joints[pm.getJointId(name)]
        assert (j_pin.idx_q, j_pin.idx_v) == (7 + i, 6 + i)
        j_mj = mm.joint(name)
        assert (j_mj.qposadr[0], j_mj.dofadr[0]) == (7 + i, 6 + i)


def test_actuators(models):
    desc, _, _, mm, _ = models
    assert mm.nu == 16
    for i, name in enumerate(JOINT_NAMES):
        act = mm.actuator(name)
        assert act.id == i
        assert mm.actuator_trnid[i, 0] == mm.joint(name).id
        assert act.gear[0] == 1.0
        limit = 32.0 if name.endswith("WHEEL") else 80.0
        np.testing.assert_array_equal(act.ctrlrange, [-limit, limit])
        assert mm.actuator_ctrllimited[i]
        assert desc.effort_limits[i] == limit


def test_limits(models):
    desc, _, _, mm, _ = models
    wheel = np.array([n.endswith("WHEEL") for n in JOINT_NAMES])
    np.testing.assert_array_equal(desc.velocity_limits[~wheel], 7.5)
    np.testing.assert_allclose(desc.velocity_limits[wheel], 50.0)
    assert np.all(np.isinf(desc.position_lower[wheel])) and np.all(
        np.isinf(desc.position_upper[wheel])
    )
    assert np.all(np.isfinite(desc.position_lower[~wheel]))
    for name, lo, hi in zip(JOINT_NAMES, desc.position_lower, desc.position_upper, strict=True):
        j = mm.joint(name)
        assert bool(mm.jnt_limited[j.id]) == np.isfinite(lo)
        if np.isfinite(lo):
            np.testing.assert_allclose(j.range, [lo, hi])
    with pytest.raises(ValueError):
        desc.effort_limits[0] = 1.0  # read-only arrays
    with pytest.raises(FrozenInstanceError):
        desc.total_mass_kg = 1.0


def test_mujoco_options(models):
    _, _, _, mm, _ = models
    assert mm.opt.timestep == 0.0005
    np.testing.assert_array_equal(mm.opt.gravity, [0, 0, -9.81])
    assert mm.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert mm.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert np.all(mm.dof_armature == 0) and np.all(mm.dof_damping == 0)
    assert np.all(mm.dof_frictionloss == 0)
    assert mj_model(timestep_s=0.001).opt.timestep == 0.001
    # sites and IMU sensors
    assert mm.site("imu").bodyid[0] == mm.body("base").id
    for leg in LEGS:
        assert mm.body(mm.site(wheel_site_name(leg)).bodyid[0]).name == f"{leg}_WHEEL_L"
    assert mm.sensor("imu_acc").type == mujoco.mjtSensor.mjSENS_ACCELEROMETER
    assert mm.sensor("imu_gyro").type == mujoco.mjtSensor.mjSENS_GYRO
    assert mm.nmesh == 0  # no visual meshes (.dae cannot be loaded by MuJoCo)


def test_wheel_axis_parallel_to_kfe(models):
    desc, pm, pd, *_ = models
    rng = np.random.default_rng(7)
    q = pin.neutral(pm)
    q[7:] = rng.uniform(-1.0, 1.0, 16)
    pin.framesForwardKinematics(pm, pd, q)
    for i, leg in enumerate(LEGS):
        kfe = pm.getJointId(f"{leg}_KFE")
        a_kfe = pd.oMi[kfe].rotation @ joint_axis_local(pm.joints[kfe])
        centre = pd.oMf[pm.getFrameId(wheel_site_name(leg))]
        a_wheel = centre.rotation @ desc.wheel_axes_local[i]
        cos = abs(a_kfe @ a_wheel) / np.linalg.norm(a_kfe) / np.linalg.norm(a_wheel)
        assert cos > 1.0 - 1e-9
        shank = centre.translation - pd.oMi[kfe].translation  # knee axis origin -> wheel centre
        angle = np.degrees(np.arccos(abs(a_wheel @ shank) / np.linalg.norm(shank)))
        log.info("%s: |cos(wheel, KFE)| = %.15f, wheel axis vs shank %.3f deg", leg, cos, angle)
        assert angle > 85.0, f"{leg}: wheel axis at {angle:.2f} deg to the shank"


def test_wheel_geometry(models):
    desc, _, _, mm, _ = models
    w = desc.wheel
    for leg in LEGS:
        g = mm.geom(wheel_geom_name(leg))
        assert g.type == mujoco.mjtGeom.mjGEOM_CYLINDER
        np.testing.assert_allclose(g.size[:2], [w.radius_m, w.width_m / 2])
        assert g.bodyid[0] == mm.body(f"{leg}_WHEEL_L").id
        np.testing.assert_allclose(g.pos, 0.0, atol=1e-15)
        cyl_axis = mm.geom_quat[g.id]
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, cyl_axis)
        assert abs(rot.reshape(3, 3)[:, 2] @ desc.wheel_axes_local[LEGS.index(leg)]) > 1 - 1e-12
        # wheel joint axis in MuJoCo = wheel axis
        assert (
            abs(mm.joint(f"{leg}_WHEEL").axis @ desc.wheel_axes_local[LEGS.index(leg)]) > 1 - 1e-12
        )
        # foot sphere collisions were replaced by the wheel
    assert not np.any(mm.geom_type == mujoco.mjtGeom.mjGEOM_SPHERE)
    urdf = ET.fromstring(desc.urdf_xml)
    for leg in LEGS:
        foot = urdf.find(f"link[@name='{leg}_FOOT']")
        assert foot.find("collision/geometry/sphere") is None
        assert foot.find("collision/geometry/cylinder") is not None  # adapter kept
    # wheel inertia: solid cylinder, 4 kg of wheels added
    assert w.inertia_axis_kgm2 == pytest.approx(0.5 * 1.0 * 0.1**2)
    assert w.inertia_perp_kgm2 == pytest.approx((3 * 0.01 + 0.04**2) / 12)
    src_mass = sum(
        float(lk.find("inertial/mass").get("value"))
        for lk in load_source_urdf().findall("link")
        if lk.find("inertial") is not None
    )
    assert desc.total_mass_kg == pytest.approx(src_mass + 4 * w.mass_kg, abs=1e-9)
    with pytest.raises(ConfigError, match="radius_m=0.0"):
        WheelParams(radius_m=0.0)


def test_original_description_has_the_defects():
    """The fix is not dead code: the installed description really is defective."""
    defects = find_inertia_defects(load_source_urdf())
    for cam in ("front", "rear", "left", "right"):
        assert "triangle" in defects[f"depth_camera_{cam}_camera"]
        assert "mass" in defects[f"depth_camera_{cam}_color_optical_frame"]
    assert "hatch" in defects
    with pytest.raises(ValueError, match="inertia"):
        mujoco.MjModel.from_xml_path(str(find_anymal_urdf()))


def test_inertias_valid_after_fix(models):
    desc, pm, _, mm, _ = models
    assert find_inertia_defects(ET.fromstring(desc.urdf_xml)) == {}
    fixed = {f.link: f for f in desc.inertia_fixes}
    assert fixed["hatch"].action == "inertia_replaced"
    assert fixed["depth_camera_front_depth_optical_frame"].action == "dropped"
    for jid in range(1, pm.njoints):  # merged bodies in Pinocchio
        inertia = pm.inertias[jid]
        assert inertia_defect(inertia.mass, inertia.inertia) is None, pm.names[jid]
    for b in range(1, mm.nbody):  # and what MuJoCo compiled (principal moments)
        i_b = np.sort(mm.body_inertia[b])
        assert mm.body_mass[b] > 0 and i_b[0] > 0 and i_b[0] + i_b[1] >= i_b[2]


def test_stance(models):
    desc, pm, pd, mm, md = models
    q = desc.q_stand_pin()
    pin.framesForwardKinematics(pm, pd, q)
    contacts = wheel_contacts_pin(pm, pd, desc)
    np.testing.assert_allclose(contacts[:, 2], 0.0, rtol=0, atol=1e-9)
    md.qpos[:] = desc.qpos_stand_mj()
    mujoco.mj_kinematics(mm, md)
    np.testing.assert_allclose(wheel_contacts_mj(mm, md, desc)[:, 2], 0.0, rtol=0, atol=1e-9)
    log.info("stand base height %.6f m, contacts %s", desc.stand_base_height_m, contacts)
    assert 0.4 < desc.stand_base_height_m < 0.8
    for i, leg in enumerate(LEGS):
        hip = pd.oMi[pm.getJointId(f"{leg}_HFE")].translation
        knee = pd.oMi[pm.getJointId(f"{leg}_KFE")].translation
        wheel = pd.oMf[pm.getFrameId(wheel_site_name(leg))].translation
        assert wheel[2] < knee[2] < hip[2]
        assert abs(wheel[0] - hip[0]) < 0.03, f"{leg}: wheel not under the hip"
        front = leg.endswith("F")
        # knees inward "><": front knees behind the hip-wheel line, hind knees in front
        assert (knee[0] < min(hip[0], wheel[0])) if front else (knee[0] > max(hip[0], wheel[0]))
        assert contacts[i, 0] == pytest.approx(wheel[0], abs=1e-12)


def test_stance_touches_ground_in_mujoco():
    """With a ground plane added through the spec, the 4 wheels touch it at the stance."""
    desc = load_description()
    spec = build_mjspec()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1], name="floor")
    mm = spec.compile()
    md = mujoco.MjData(mm)
    md.qpos[:] = desc.qpos_stand_mj()
    md.qpos[2] -= 1e-3  # 1 mm penetration: MuJoCo creates contacts for dist < margin = 0
    mujoco.mj_forward(mm, md)
    floor = mm.geom("floor").id
    wheels = {mm.geom(wheel_geom_name(leg)).id for leg in LEGS}
    touching = set()
    for c in md.contact[: md.ncon]:
        pair = {int(c.geom1), int(c.geom2)}
        assert floor in pair, "robot geoms must not self-collide"
        touching |= pair & wheels
        assert c.dist == pytest.approx(-1e-3, abs=1e-6)
    assert touching == wheels


def test_contact_point_function():
    # wheel axis along y, plane z: bottom of the rim
    np.testing.assert_allclose(wheel_contact_point([1, 2, 3], [0, 1, 0], 0.1), [1, 2, 2.9])
    # tilted normal in the wheel plane and out of it; broadcasting over wheels
    c = np.zeros((2, 3))
    a = np.array([[0, 1, 0], [0, 2, 0]])
    p = wheel_contact_point(c, a, 0.1, [1, 1, 1])
    np.testing.assert_allclose(p, np.tile(-0.1 * np.array([1, 0, 1]) / np.sqrt(2), (2, 1)))
    with pytest.raises(ValueError):
        wheel_contact_point([0, 0, 0], [0, 0, 1], 0.1)


def test_cached_and_fresh_models():
    assert load_description() is load_description()
    assert pin_model() is not pin_model()


def test_missing_urdf_is_a_model_error(monkeypatch, tmp_path):
    fake = tmp_path / "nowhere" / "anymal.urdf"
    monkeypatch.setattr(source_mod, "_candidates", lambda: [fake])
    with pytest.raises(ModelError, match="nowhere"):
        find_anymal_urdf()
