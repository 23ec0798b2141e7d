"""Sensor and environment faults, in the plant.

:class:`PlantFaults` holds a run's ``sensor.*`` (IMU) and ``env.*`` faults (the others
are ignored). Sensor faults act on the IMU model's output, as the sensor would deliver
it: a bias step, a frozen sample (the last one repeated), dropouts (NaN: no sample),
gyro saturation. Environment faults act on the world before a tick's physics: a push
(an impulse on the base over one tick), a friction change under one wheel, a payload
(the base's mass). Each fault draws from its own generator (run seed and place).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import mujoco
import numpy as np

from faults.spec import FaultSpec, seed_sequence
from robot_model import LEGS, wheel_geom_name

#: The types this module injects.
INJECTED = ("sensor.imu_bias", "sensor.imu_freeze", "sensor.imu_dropout",
            "sensor.gyro_saturation", "env.push", "env.friction", "env.payload")


@dataclasses.dataclass
class _Fault:
    spec: FaultSpec
    index: int
    rng: np.random.Generator
    injected_at_s: float | None = None
    done: bool = False
    saved: object = None


class PlantFaults:
    def __init__(self, specs: Sequence[FaultSpec], run_seed: int) -> None:
        self.faults = [_Fault(s, i, np.random.default_rng(seed_sequence(run_seed, i)))
                       for i, s in enumerate(specs) if s.type in INJECTED]
        self._last_imu: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def empty(self) -> bool:
        return not self.faults

    def _active(self, f: _Fault, t_s: float) -> bool:
        on = f.spec.active(t_s)
        if on and f.injected_at_s is None:
            f.injected_at_s = t_s
        return on

    def imu(self, t_s: float, accel: np.ndarray, gyro: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
        """The IMU sample (3,) each at ``t_s`` as the faulty sensor delivers it."""
        a, g = np.array(accel, float), np.array(gyro, float)
        frozen = None
        for f in self.faults:
            kind = f.spec.type
            if not kind.startswith("sensor.") or not self._active(f, t_s):
                continue
            if kind == "sensor.imu_bias":
                a += float(f.spec.param("accel_mps2"))
                g += float(f.spec.param("gyro_radps"))
            elif kind == "sensor.gyro_saturation":
                r = float(f.spec.param("range_radps"))
                g = np.clip(g, -r, r)
            elif kind == "sensor.imu_freeze":
                frozen = self._last_imu
            elif kind == "sensor.imu_dropout":
                p = 1.0 if f.spec.p is None else f.spec.p
                if p >= 1.0 or f.rng.random() < p:
                    a[:], g[:] = math.nan, math.nan
        if frozen is not None:
            return frozen[0].copy(), frozen[1].copy()
        self._last_imu = (a.copy(), g.copy())
        return a, g

    def before_step(self, t_s: float, model: mujoco.MjModel, data: mujoco.MjData,
                    tick_s: float) -> None:
        """Environment faults acting over the tick starting at ``t_s``."""
        base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "base")
        for f in self.faults:
            kind = f.spec.type
            if not kind.startswith("env."):
                continue
            on = self._active(f, t_s)
            if kind == "env.push":
                if on and not f.done:
                    f.done = True
                    d = math.radians(float(f.spec.param("direction_deg")))
                    w, x, y, z = data.qpos[3:7]
                    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
                    force = float(f.spec.param("impulse_ns")) / tick_s
                    data.xfrc_applied[base, :3] = (force * math.cos(yaw + d),
                                                   force * math.sin(yaw + d), 0.0)
                    f.saved = True
                elif f.saved:
                    data.xfrc_applied[base, :3] = 0.0
                    f.saved = None
            elif kind == "env.friction":
                g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM,
                                      wheel_geom_name(LEGS[LEGS.index(str(f.spec.target))]))
                if on and f.saved is None:
                    f.saved = model.geom_friction[g].copy()
                    model.geom_friction[g, 0] = float(f.spec.param("mu"))
                elif not on and f.saved is not None and f.injected_at_s is not None:
                    model.geom_friction[g] = f.saved
                    f.saved = None
            elif kind == "env.payload":
                if on and f.saved is None:
                    f.saved = float(model.body_mass[base])
                    model.body_mass[base] = max(f.saved + float(f.spec.param("mass_kg")), 1.0)
                elif not on and f.saved is not None and f.injected_at_s is not None:
                    model.body_mass[base] = f.saved
                    f.saved = None

    def injections(self) -> dict[int, float]:
        return {f.index: f.injected_at_s for f in self.faults if f.injected_at_s is not None}
