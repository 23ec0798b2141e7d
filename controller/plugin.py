"""A user's controller or estimator inside the locomotion loop.

``controller.type`` (and ``estimator.type``) may name a class instead of a built-in
choice: ``package.module:Class`` or an entry point of ``rollerwalk.controllers``
(``rollerwalk.estimators``), see ``rwlink.plugins``. The class replaces the built-in
part inside the 400 Hz loop, so it runs on the drives through CAN (or on the ideal
actuators) exactly as the WBC does:

- a controller: ``step(ControllerInputs) -> JointTargets`` (any object with ``q_des,
  dq_des, tau_ff, kp, kd``, (16,) each: the drives' joint law
  tau = tau_ff + kp (q_des - q) + kd (dq_des - dq)). It runs from the first tick (no
  impedance stand in front of it). A command that is not usable (wrong shape, not
  finite, a negative gain) is replaced by the impedance hold for that tick and counted
  (``wbc_unusable_steps``); ``locomotion.max_consecutive_failures`` in a row latch the
  hold (mode ``fallback``). An exception ends the loop: supervision acts by its policy.
- an estimator: the built-in EKF's interface, ``initialize(q_joints, accel,
  position_xy, yaw_rad, ground_height_m, time_s)`` on the first tick and ``step(time_s,
  dt_s, accel, gyro, q, dq, tau)`` after, each returning an
  ``estimator.EstimatorOutput``.

Both are built as ``Class(setup)`` with a :class:`LoopSetup`; their ``Config`` (if any)
is parsed from the section's ``params``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from controller.config import BUILTIN_CONTROLLERS, BUILTIN_ESTIMATORS
from estimator import EstimatorOutput
from robot_model.robot import RobotDescription
from rwlink import plugins

N_JOINTS = 16
ESTIMATOR_METHODS: tuple[str, ...] = ("initialize", "step")


@dataclass(frozen=True)
class LoopSetup:
    """What a controller or estimator of the loop is built from.

    desc: the robot (masses, stance posture ``q_stand_joints``, limits, wheel radius).
    tick_s: the loop period [s]. seed: the run seed (``np.random.default_rng([seed,
    ...])`` for a generator of its own). config: its parsed ``Config`` (or None).
    """

    desc: RobotDescription
    tick_s: float
    seed: int
    config: Any = None


@dataclass(frozen=True, eq=False)
class ControllerInputs:
    """One tick of the loop as a controller sees it.

    t_s, dt_s: sim time and loop period [s]. estimate: the estimator's output of this
    tick. q, dq, tau: the drives' joint positions [rad], velocities [rad/s], torques
    [N m], (16,) each. command: the velocity command in force (forward [m/s], yaw rate
    [rad/s]): the mission's script or a fresh teleop command.
    """

    t_s: float
    dt_s: float
    estimate: EstimatorOutput
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    command: tuple[float, float]


@dataclass(frozen=True, eq=False)
class JointTargets:
    """A joint command (16,) each: the drives' joint law's setpoints and gains."""

    q_des: np.ndarray
    dq_des: np.ndarray
    tau_ff: np.ndarray
    kp: np.ndarray
    kd: np.ndarray


class Controller(Protocol):
    def step(self, inputs: ControllerInputs) -> Any: ...


COMMAND_FIELDS = ("q_des", "dq_des", "tau_ff", "kp", "kd")


def usable_command(out: Any) -> JointTargets | None:
    """``out`` as JointTargets of float arrays (16,) if it is usable: every field there,
    of 16 finite values, gains >= 0; else None."""
    try:
        arrays = [np.array(getattr(out, f), dtype=float).reshape(N_JOINTS) for f in COMMAND_FIELDS]
    except (AttributeError, TypeError, ValueError):
        return None
    if not all(np.isfinite(a).all() for a in arrays) or (arrays[3] < 0).any() \
            or (arrays[4] < 0).any():
        return None
    return JointTargets(*arrays)


def build_controller(name: str, params: Any, setup: LoopSetup) -> Any:
    """The user controller ``name`` (``controller.type``) built with its params."""
    cls, cfg = plugins.resolve(name, "controller", "$.controller.type", params)
    return cls(LoopSetup(setup.desc, setup.tick_s, setup.seed, cfg))


def build_estimator(name: str, params: Any, setup: LoopSetup) -> Any:
    """The user estimator ``name`` (``estimator.type``) built with its params."""
    cls, cfg = plugins.resolve(name, "estimator", "$.estimator.type", params, ESTIMATOR_METHODS)
    return cls(LoopSetup(setup.desc, setup.tick_s, setup.seed, cfg))


__all__ = ["BUILTIN_CONTROLLERS", "BUILTIN_ESTIMATORS", "ESTIMATOR_METHODS", "Controller",
           "ControllerInputs", "JointTargets", "LoopSetup", "build_controller",
           "build_estimator", "usable_command"]
