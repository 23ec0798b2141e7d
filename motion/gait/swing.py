"""Swing-leg references: wheel height profile along the terrain normal, and footholds.

Height profile. The thesis (ch. 4.4) optimises the wheel's swing as two quintic
splines meeting at the maximum swing height at mid-swing. As a fixed
reference we use the single polynomial with the same boundary conditions,

    z(p) = 64 h p^3 (1 - p)^3,     p = swing phase in [0, 1],

which has zero height, velocity and acceleration at lift-off and touch-down
(the wheel leaves and meets the ground without a jump in contact force), is
symmetric with its apex z(1/2) = h, and is smooth everywhere. Heights are
offsets of the wheel's contact point along the terrain normal above the
terrain plane; time derivatives follow from the swing duration T_sw as
dz/dt = z'(p) / T_sw, d2z/dt2 = z''(p) / T_sw^2.

Foothold. Raibert-style heuristic: the touch-down point is the hip projected
on the terrain, moved by half the stance displacement (the neutral point, so
the wheel is under the hip at mid-stance) and by a velocity-error feedback
scaled by the inverted-pendulum time constant sqrt(h_hip / g) (thesis eq.
4.11, after Gehring et al. 2016 and Raibert 1986).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rwlink.config import positive, positive_fields

G_MPS2 = 9.81
DEFAULT_APEX_HEIGHT_M = 0.1


@dataclass(frozen=True)
class SwingSample:
    """Swing height reference along the terrain normal; arrays share the phase's shape.

    pos_m: height above the terrain [m].
    vel_mps: its time derivative [m/s].
    acc_mps2: its second time derivative [m/s^2].
    """

    pos_m: np.ndarray
    vel_mps: np.ndarray
    acc_mps2: np.ndarray


def swing_height(phase: np.ndarray | float, swing_duration_s: float,
                 apex_height_m: float = DEFAULT_APEX_HEIGHT_M) -> SwingSample:
    """Height of the swinging wheel's contact point above the terrain.

    Args:
        phase: swing phase(s) in [0, 1] (0 = lift-off, 1 = touch-down), any shape;
            values outside are clamped (the leg is on the ground: all zero).
        swing_duration_s: swing duration T_sw [s], > 0.
        apex_height_m: maximum height h [m] reached at phase 1/2, >= 0.

    Returns:
        SwingSample with arrays of the phase's shape.
    """
    positive("", "swing_duration_s", swing_duration_s)
    positive("", "apex_height_m", apex_height_m, allow_zero=True)
    # Clamping is enough outside the swing: z and both derivatives vanish at p = 0 and p = 1.
    p = np.clip(np.asarray(phase, dtype=float), 0.0, 1.0)
    q = 1.0 - p
    h = 64.0 * apex_height_m
    z = h * p**3 * q**3
    dz = h * 3.0 * p**2 * q**2 * (q - p)  # d/dp of p^3 q^3
    ddz = h * 6.0 * p * q * (q * q - 3.0 * p * q + p * p)
    T = swing_duration_s
    return SwingSample(pos_m=z, vel_mps=dz / T, acc_mps2=ddz / T**2)


@dataclass(frozen=True)
class FootholdGains:
    """Gains of the Raibert foothold heuristic.

    k_feedback: dimensionless gain on the velocity error, multiplied by sqrt(h_hip / g) [s];
        >= 0. Stepping further in the direction of (v - v_ref) decelerates the base.
    """

    k_feedback: float = 0.3

    def __post_init__(self) -> None:
        positive_fields(self, "k_feedback", allow_zero=True)


def hip_velocity_xy(v_base_xy_mps: np.ndarray, yaw_rate_radps: float,
                    hip_offset_xy_m: np.ndarray) -> np.ndarray:
    """Velocity of each hip in the terrain plane, v_B + omega_z x r_BH.

    Args:
        v_base_xy_mps: (2,) base velocity in the terrain plane [m/s].
        yaw_rate_radps: base yaw rate about the terrain normal [rad/s].
        hip_offset_xy_m: (..., 2) hip positions relative to the base [m], same frame.

    Returns:
        (..., 2) hip velocities [m/s].
    """
    r = np.asarray(hip_offset_xy_m, dtype=float)
    w_cross_r = yaw_rate_radps * np.stack([-r[..., 1], r[..., 0]], axis=-1)
    return np.asarray(v_base_xy_mps, dtype=float) + w_cross_r


def raibert_foothold(hip_xy_m: np.ndarray, v_hip_xy_mps: np.ndarray, v_ref_xy_mps: np.ndarray,
                     stance_duration_s: np.ndarray | float, hip_height_m: float,
                     gains: FootholdGains = FootholdGains(), g_mps2: float = G_MPS2) -> np.ndarray:
    """Touch-down position of a wheel in the terrain plane.

        r_td = r_hip + v T_st / 2 + k sqrt(h / g) (v - v_ref)

    Args:
        hip_xy_m: (..., 2) hip position projected on the terrain [m], at touch-down
            (predict it with the base velocity over the remaining swing if needed).
        v_hip_xy_mps: (..., 2) measured hip velocity in the terrain plane [m/s].
        v_ref_xy_mps: (..., 2) reference hip velocity [m/s].
        stance_duration_s: stance duration T_st [s] of the coming stance, scalar or (...,).
        hip_height_m: hip height h above the terrain [m], > 0.
        gains: feedback gain.
        g_mps2: gravitational acceleration [m/s^2].

    Returns:
        (..., 2) foothold [m], same frame as hip_xy_m.

    Sign: the thesis writes the feedback as k (v_ref - v); we use (v - v_ref) with
    k >= 0, the direction that stabilises (a base faster than commanded steps further
    ahead and is slowed down).
    """
    positive("", "hip_height_m", hip_height_m)
    v = np.asarray(v_hip_xy_mps, dtype=float)
    t_st = np.asarray(stance_duration_s, dtype=float)[..., None]
    feedforward = 0.5 * v * t_st
    v_err = v - np.asarray(v_ref_xy_mps, dtype=float)
    feedback = gains.k_feedback * math.sqrt(hip_height_m / g_mps2) * v_err
    return np.asarray(hip_xy_m, dtype=float) + feedforward + feedback
