"""Scripted velocity commands of a mission: keyframes in sim time, linear in between.

A mission's command is part of its configuration so that a lockstep run stays a
pure function of the seed; a live teleop command (Zenoh) overrides it while it is
fresh. Units: forward speed m/s along the base heading, yaw rate rad/s.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rwlink.config import positive_fields
from rwlink.errors import ConfigError

#: The thesis' top driving speed is 4 m/s; the wheels allow 5 m/s (25 % margin).
MAX_FORWARD_MPS = 4.5
MAX_YAW_RATE_RADPS = 1.5


@dataclass(frozen=True)
class Keyframe:
    """The command at sim time ``t_s`` [s]: ``forward_mps`` [m/s], ``yaw_rate_radps`` [rad/s]."""

    t_s: float
    forward_mps: float = 0.0
    yaw_rate_radps: float = 0.0

    def __post_init__(self) -> None:
        positive_fields(self, "t_s", allow_zero=True)
        if not abs(self.forward_mps) <= MAX_FORWARD_MPS:
            raise ConfigError(f"forward_mps={self.forward_mps!r}: must be within "
                              f"+-{MAX_FORWARD_MPS} m/s")
        if not abs(self.yaw_rate_radps) <= MAX_YAW_RATE_RADPS:
            raise ConfigError(f"yaw_rate_radps={self.yaw_rate_radps!r}: must be within "
                              f"+-{MAX_YAW_RATE_RADPS} rad/s")


@dataclass(frozen=True)
class CommandProfile:
    """Piecewise-linear command through ``keyframes`` (strictly increasing ``t_s``);
    before the first keyframe the command is zero, after the last it holds."""

    keyframes: tuple[Keyframe, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        t = [k.t_s for k in self.keyframes]
        if any(b <= a for a, b in zip(t, t[1:], strict=False)):
            raise ConfigError(f"keyframes: t_s must increase strictly, got {t}")

    def at(self, t_s: float) -> tuple[float, float]:
        """(forward_mps, yaw_rate_radps) at sim time ``t_s``."""
        kf = self.keyframes
        if not kf or t_s < kf[0].t_s:
            return 0.0, 0.0
        t = [k.t_s for k in kf]
        v = float(np.interp(t_s, t, [k.forward_mps for k in kf]))
        w = float(np.interp(t_s, t, [k.yaw_rate_radps for k in kf]))
        return v, w
