"""State estimator of the wheeled ANYmal: a pure library (no middleware, no wall clock).

Public API:

* :class:`StateEstimator` -- ``initialize(q_joints, accel, ...)`` then one
  ``step(time_s, dt_s, accel, gyro, q, dq, tau) -> EstimatorOutput`` per tick.
* :class:`EstimatorOutput` -- the frozen per-tick record.
* :class:`EstimatorParams` (``EstimatorParams.from_imu(ImuParams)``) and its parts.
* :func:`accuracy` -- the run report's four estimator figures from arrays.
"""

from .accuracy import accuracy
from .estimator import EstimatorOutput, StateEstimator, level_from_accel, rest_pose_state
from .params import (
    ContactDetectionParams,
    EkfNoise,
    EstimatorParams,
    InitialStd,
    MomentumObserverParams,
    TerrainParams,
)

__all__ = [
    "ContactDetectionParams",
    "EkfNoise",
    "EstimatorOutput",
    "EstimatorParams",
    "InitialStd",
    "MomentumObserverParams",
    "StateEstimator",
    "TerrainParams",
    "accuracy",
    "level_from_accel",
    "rest_pose_state",
]
