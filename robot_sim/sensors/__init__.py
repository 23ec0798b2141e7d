"""Sensor models (pure numpy): IMU with noise and bias random walk, joint encoders.

The IMU's datasheet record is ``robot_model.imu.ImuParams`` (the estimator reads it too)."""

from .encoders import EncoderModel, EncoderParams
from .imu import ImuModel, ImuState

__all__ = ["EncoderModel", "EncoderParams", "ImuModel", "ImuState"]
