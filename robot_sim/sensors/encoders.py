"""Joint encoder model: additive Gaussian noise, then quantization of the position.

Per joint: ``q_meas = res * round((q + N(0, sigma_q^2)) / res)`` (no quantization when
``res = 0``) and ``dq_meas = dq + N(0, sigma_dq^2)``. Noise is added before quantizing
because the encoder digitises a physical angle that is already perturbed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rwlink.config import non_negative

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
            object.__setattr__(self, name, non_negative("encoder", name, getattr(self, name)))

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

    def measure_floats(self, q: Sequence[float], dq: Sequence[float]
                       ) -> tuple[list[float], list[float]]:
        """:meth:`measure` as Python floats: the same draws and the same numbers, to the bit.

        For the few joints of one CAN bus (4), numpy's per-call overhead was most of the
        cost of :meth:`measure` (~10 array operations per STATE), and the caller wanted
        floats anyway. ``q`` rad and ``dq`` rad/s, (n,) each.
        """
        q_a, dq_a = np.asarray(q, dtype=np.float64), np.asarray(dq, dtype=np.float64)
        if q_a.ndim != 1 or dq_a.shape != q_a.shape:
            raise ValueError(f"q and dq must be 1-D of one length, got {q_a.shape}, {dq_a.shape}")
        q_l, dq_l = q_a.tolist(), dq_a.tolist()
        n = len(q_l)
        p = self.params
        z = self._rng.standard_normal(2 * n).tolist()
        sq, sdq, res = p.position_noise_std_rad, p.velocity_noise_std_radps, p.position_resolution_rad
        q_m, dq_m = [], []
        for i in range(n):
            x = q_l[i] + sq * z[i]
            dq_m.append(dq_l[i] + sdq * z[n + i])
            if res > 0.0:
                y = x / res
                if y - y != 0.0:  # inf, NaN: through, as np.rint passes them
                    x = y * res
                else:
                    # round() is np.rint (half to even, an exact integer), but for the
                    # sign of a zero: np.rint(-0.3) is -0.0.
                    r = round(y)
                    x = r * res if r else math.copysign(0.0, y) * res
            q_m.append(x)
        return q_m, dq_m

    def state(self) -> dict:
        """Generator state snapshot for :meth:`set_state` (the model has no other state)."""
        return c.rng_state(self._rng)

    def set_state(self, state: dict) -> None:
        """Restore a :meth:`state` snapshot; later samples repeat exactly."""
        self._rng.bit_generator.state = c.rng_state_copy(state)
