"""Sensor models (pure numpy): IMU with noise and bias random walk, joint encoders."""

from .encoders import EncoderModel, EncoderParams
from .imu import ImuModel, ImuParams, ImuState

__all__ = ["EncoderModel", "EncoderParams", "ImuModel", "ImuParams", "ImuState"]
