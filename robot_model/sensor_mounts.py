"""Where the robot's exteroceptive sensors sit on the base: the extrinsics both sides share.

The plant casts its rays from these frames and the perception PC turns the sensor-frame
points back into the odometry frame with the same records, composed with its own (EKF)
base pose. NumPy only: the onboard side imports this without MuJoCo.

Placements are the ANYmal C description's sensor frames (``example-robot-data``,
``anymal_c_simple_description/urdf/anymal.urdf``), relative to the ``base`` link:

* ``lidar``: frame ``lidar`` (the Velodyne VLP-16 on its cage at the rear of the top
  shell), 0.1422 m above the base origin, yawed -90 deg (the puck's own y-forward
  convention);
* ``depth_front`` / ``depth_rear``: frames ``depth_camera_front_camera`` and
  ``depth_camera_rear_camera`` (Intel RealSense D435 housings in the front and rear
  faces), x along the optical axis, pitched 30 deg down;
* ``camera_front`` / ``camera_rear``: frames ``wide_angle_camera_front_camera`` and
  ``wide_angle_camera_rear_camera`` (the colour cameras the artifact detector looks
  through), level, 0.015 m above the base origin.

Every sensor frame has x forward (the optical axis for a camera, azimuth 0 for the
LiDAR), y left, z up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robot_model.so3 import quat_wxyz_from_rpy_deg, rot_from_wxyz_batch
from rwlink.errors import ConfigError


@dataclass(frozen=True)
class SensorMount:
    """A sensor frame S fixed to the base B.

    name: the sensor's name (the ``sensor`` field of its messages).
    pos_B_m (3,): origin of S in B [m]. quat_BS_wxyz (4,): rotation S -> B.
    urdf_frame: the description frame it is taken from.
    """

    name: str
    pos_B_m: tuple[float, float, float]
    quat_BS_wxyz: tuple[float, float, float, float]
    urdf_frame: str

    def __post_init__(self) -> None:
        if len(self.pos_B_m) != 3 or not all(math.isfinite(v) for v in self.pos_B_m):
            raise ConfigError(f"mount {self.name}: pos_B_m must be 3 finite values, got {self.pos_B_m}")
        n = math.sqrt(sum(v * v for v in self.quat_BS_wxyz))
        if len(self.quat_BS_wxyz) != 4 or not abs(n - 1.0) < 1e-9:
            raise ConfigError(f"mount {self.name}: quat_BS_wxyz must be a unit quaternion, "
                             f"got {self.quat_BS_wxyz}")

    @property
    def R_BS(self) -> np.ndarray:
        """(3, 3) rotation S -> B."""
        return rot_from_wxyz_batch(np.array(self.quat_BS_wxyz))

    def T_BS(self) -> np.ndarray:
        """(4, 4) homogeneous transform S -> B."""
        T = np.eye(4)
        T[:3, :3] = self.R_BS
        T[:3, 3] = self.pos_B_m
        return T

    def world_pose(self, base_pos_W: np.ndarray, R_WB: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The sensor's origin (3,) and rotation S -> W (3, 3) for a base pose in W."""
        R_WB = np.asarray(R_WB, dtype=np.float64)
        return (np.asarray(base_pos_W, dtype=np.float64) + R_WB @ np.array(self.pos_B_m),
                R_WB @ self.R_BS)


LIDAR = SensorMount("lidar", (-0.364, 0.0, 0.1422), quat_wxyz_from_rpy_deg(0.0, 0.0, -90.0), "lidar")
DEPTH_FRONT = SensorMount("depth_front", (0.46165, 0.0, -0.0292), quat_wxyz_from_rpy_deg(0.0, 30.0, 0.0),
                          "depth_camera_front_camera")
DEPTH_REAR = SensorMount("depth_rear", (-0.46165, 0.0, -0.0292),
                         quat_wxyz_from_rpy_deg(0.0, 30.0, 180.0), "depth_camera_rear_camera")

CAMERA_FRONT = SensorMount("camera_front", (0.513, 0.0, 0.01497), quat_wxyz_from_rpy_deg(0.0, 0.0, 0.0),
                           "wide_angle_camera_front_camera")
CAMERA_REAR = SensorMount("camera_rear", (-0.513, 0.0, 0.01497),
                          quat_wxyz_from_rpy_deg(0.0, 0.0, 180.0), "wide_angle_camera_rear_camera")

MOUNTS: dict[str, SensorMount] = {m.name: m for m in (LIDAR, DEPTH_FRONT, DEPTH_REAR,
                                                      CAMERA_FRONT, CAMERA_REAR)}
"""Sensor name -> mount."""


def mount(name: str) -> SensorMount:
    """The mount of sensor ``name``; a clear error naming the valid sensors otherwise."""
    try:
        return MOUNTS[name]
    except KeyError:
        raise ConfigError(f"unknown sensor {name!r}; valid sensors: {', '.join(MOUNTS)}") from None
