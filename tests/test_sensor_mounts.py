"""The sensor mounts both sides share are the ANYmal C description's sensor frames."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from robot_model import find_anymal_urdf
from robot_model.sensor_mounts import MOUNTS, SensorMount
from robot_model.so3 import quat_wxyz_from_rpy_deg, rot_from_wxyz_batch
from rwlink.errors import ConfigError


@pytest.mark.parametrize("name", sorted(MOUNTS))
def test_mount_is_the_description_frame(name: str) -> None:
    m = MOUNTS[name]
    model = pin.buildModelFromUrdf(find_anymal_urdf(), pin.JointModelFreeFlyer())
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    base = data.oMf[model.getFrameId("base")]
    f = base.actInv(data.oMf[model.getFrameId(m.urdf_frame)])
    assert np.allclose(m.pos_B_m, f.translation, atol=1e-6)
    assert np.allclose(m.R_BS, f.rotation, atol=1e-9)


def test_rotations() -> None:
    q = quat_wxyz_from_rpy_deg(10.0, -20.0, 30.0)
    R = rot_from_wxyz_batch(np.array(q))
    assert np.allclose(R, pin.rpy.rpyToMatrix(*np.radians([10.0, -20.0, 30.0])))
    T = MOUNTS["lidar"].T_BS()
    o, R_WS = MOUNTS["lidar"].world_pose(np.array([1.0, 2.0, 0.5]), np.eye(3))
    assert np.allclose(o, [1.0 - 0.364, 2.0, 0.5 + 0.1422]) and np.allclose(R_WS, T[:3, :3])
    with pytest.raises(ConfigError, match="unit quaternion"):
        SensorMount("x", (0.0, 0.0, 0.0), (1.0, 1.0, 0.0, 0.0), "none")
