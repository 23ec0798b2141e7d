"""Accuracy figures of an estimated base trajectory against ground truth (run report).

Definitions (samples k = 0..T-1, world frame):
    velocity_rmse_mps: sqrt(mean_k |v_est - v_true|^2) (3-D).
    position_drift_pct: |e_p[T-1] - e_p[0]| / path length * 100, with e_p = p_est - p_true
        and the path length the sum of |p_true[k+1] - p_true[k]| (NaN if it is ~0).
    roll_pitch_rmse_deg: RMS over k of the tilt error: the horizontal part (x, y) of the
        world-frame rotation error log(R_est R_true^T).
    yaw_drift_deg: |wrap(e_yaw[T-1] - e_yaw[0])|, e_yaw the heading error (ZYX yaw of
        R_est minus that of R_true).
"""

from __future__ import annotations

import numpy as np

from robot_model.so3 import log_batch, rot_from_wxyz_batch


def accuracy(est_pos: np.ndarray, est_quat_wxyz: np.ndarray, est_vel: np.ndarray,
             true_pos: np.ndarray, true_quat_wxyz: np.ndarray,
             true_vel: np.ndarray) -> dict[str, float]:
    """The four estimator figures of the run report (module doc).

    Args:
        est_pos, true_pos: (T, 3) base positions [m], W.
        est_quat_wxyz, true_quat_wxyz: (T, 4) base orientations (body -> world).
        est_vel, true_vel: (T, 3) base linear velocities [m/s], W.

    Returns:
        dict with velocity_rmse_mps, position_drift_pct, roll_pitch_rmse_deg,
        yaw_drift_deg (floats).
    """
    ep, tp = np.asarray(est_pos, float), np.asarray(true_pos, float)
    ev, tv = np.asarray(est_vel, float), np.asarray(true_vel, float)
    eq, tq = np.asarray(est_quat_wxyz, float), np.asarray(true_quat_wxyz, float)
    T = ep.shape[0]
    for name, a, d in (("est_pos", ep, 3), ("true_pos", tp, 3), ("est_vel", ev, 3),
                       ("true_vel", tv, 3), ("est_quat_wxyz", eq, 4), ("true_quat_wxyz", tq, 4)):
        if a.shape != (T, d):
            raise ValueError(f"{name} must have shape ({T}, {d}), got {a.shape}")
    if T < 2:
        raise ValueError("need at least 2 samples")
    vel_rmse = float(np.sqrt(np.mean(np.sum((ev - tv) ** 2, axis=1))))
    path = float(np.sum(np.linalg.norm(np.diff(tp, axis=0), axis=1)))
    e_p = ep - tp
    drift = float(np.linalg.norm(e_p[-1] - e_p[0]) / path * 100.0) if path > 1e-6 else float("nan")
    Re, Rt = rot_from_wxyz_batch(eq), rot_from_wxyz_batch(tq)
    err = log_batch(Re @ np.transpose(Rt, (0, 2, 1)))
    rp = float(np.degrees(np.sqrt(np.mean(err[:, 0] ** 2 + err[:, 1] ** 2))))
    yaw_e = np.arctan2(Re[:, 1, 0], Re[:, 0, 0]) - np.arctan2(Rt[:, 1, 0], Rt[:, 0, 0])
    d_yaw = (yaw_e[-1] - yaw_e[0] + np.pi) % (2.0 * np.pi) - np.pi
    return {"velocity_rmse_mps": vel_rmse, "position_drift_pct": drift,
            "roll_pitch_rmse_deg": rp, "yaw_drift_deg": float(abs(np.degrees(d_yaw)))}
