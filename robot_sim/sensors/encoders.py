"""Joint encoder model: additive Gaussian noise, then quantization of the position.

Per joint: ``q_meas = res * round((q + N(0, sigma_q^2)) / res)`` (no quantization when
``res = 0``) and ``dq_meas = dq + N(0, sigma_dq^2)``. Noise is added before quantizing
because the encoder digitises a physical angle that is already perturbed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _common as c


@dataclass(frozen=True)
class EncoderParams:
    """Encoder parameters, shared by all joints.

    Fields:
        position_resolution_rad: rad, quantization step (0 = none). Default: an 18-bit
            absolute encoder, 2*pi / 2**18 (about 2.4e-5 rad).
        position_noise_std_rad: rad, white noise on the position before quantization.
        velocity_noise_std_radps: rad/s, white noise on the reported velocity.
    """

    position_resolution_rad: float = 2 * math.pi / 2**18
    position_noise_std_rad: float = 0.0
    velocity_noise_std_radps: float = 0.01

    def __post_init__(self) -> None:
        for name in ("position_resolution_rad", "position_noise_std_rad",
                     "velocity_noise_std_radps"):
            object.__setattr__(self, name, c.non_negative("encoder", name, getattr(self, name)))

    @classmethod
    def ideal(cls) -> EncoderParams:
        """No quantization, no noise (measurements equal the truth)."""
        return cls(0.0, 0.0, 0.0)


class EncoderModel:
    """Noisy, quantized joint encoders for ``n`` joints.

    Draws from ``rng`` per :meth:`measure`: position noise (n,), then velocity noise (n,).
    """

    def __init__(self, params: EncoderParams, rng: np.random.Generator) -> None:
        self.params = params
        self._rng = c.check_rng(rng)

    def measure(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Measure joint positions ``q`` (n,) in rad and velocities ``dq`` (n,) in rad/s.

        Returns ``(q_meas (n,) rad, dq_meas (n,) rad/s)``, new arrays.
        """
        q_arr = c.vector("q", q)
        if q_arr.ndim != 1:
            raise ValueError(f"q must be 1-D (n,), got shape {q_arr.shape}")
        dq_arr = c.vector("dq", dq, q_arr.shape)
        p, n = self.params, q_arr.shape[0]
        # One draw of 2n: the same numbers as n then n (a generator fills sequentially), one
        # call less; np.rint is what np.round does at 0 decimals (half to even), without its
        # Python wrapper. Both ran per bus and tick in the drives' STATE path.
        z = self._rng.standard_normal(2 * n)
        q_meas = q_arr + p.position_noise_std_rad * z[:n]
        if p.position_resolution_rad > 0.0:
            res = p.position_resolution_rad
            q_meas = np.rint(q_meas / res) * res
        dq_meas = dq_arr + p.velocity_noise_std_radps * z[n:]
        return q_meas, dq_meas

    def state(self) -> dict:
        """Generator state snapshot for :meth:`set_state` (the model has no other state)."""
        return c.rng_state(self._rng)

    def set_state(self, state: dict) -> None:
        """Restore a :meth:`state` snapshot; later samples repeat exactly."""
        self._rng.bit_generator.state = c.rng_state_copy(state)
