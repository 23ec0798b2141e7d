"""Error-state EKF for a wheeled-legged robot (after Bloesch et al., RSS 2012 / 2013).

State (nominal), all in world W unless noted:
    p (3,) base position [m], v (3,) base velocity [m/s], R (3, 3) base orientation
    (body -> world), b_a (3,) accelerometer bias [m/s^2], b_g (3,) gyro bias [rad/s]
    (both in the IMU = base frame), c (4, 3) wheel contact points [m].
Error state (27,): ``[dp, dv, dtheta, db_a, db_g, dc_LF, dc_RF, dc_LH, dc_RH]`` with the
orientation error on the left, in world: ``R = exp(dtheta) R_hat``.

Process model (one Euler step of length dt with the IMU sample held over it)::

    a = R (f_m - b_a) + g          f_m: specific force, IMU frame
    p+ = p + v dt + a dt^2 / 2
    v+ = v + a dt
    R+ = R exp((w_m - b_g) dt)     w_m: angular rate, IMU frame
    c+ = c + R (u + G (w_m - b_g)) dt
                                   u (4, 3): rolling velocity of each contact point from
                                   the joint rates, G (4, 3, 3): its part per unit base
                                   rate, both base frame

Unlike a legged robot's stationary foot, a wheel's contact point moves: its velocity is
the one of the geometric contact point, ``r * omega_wheel * rolling_direction``
(see :mod:`estimator.kinematics`), and slip is process noise (larger along the rolling
direction). Legs not in contact get large process noise. The rolling velocity is known
in the base frame only: rotating it into W with the estimated R makes the contact
points' motion depend on the orientation (and, through the wheel's absolute spin, on the
gyro bias), and F carries those terms. Without them a pitch error tilts the contact
points' path out of the ground while the filter believes it is exact: with the IMU
telling the same story (a pitch error during a forward acceleration a shows up as a
vertical acceleration a * pitch) the base and the contacts sink or climb together at
speed * pitch, unobserved.
Measurement: ``s_i = R^T (c_i - p)``, the base->contact vector in the base frame that the
joint encoders give through the leg kinematics.

The covariance arithmetic is the one of filterpy's functional ``predict``/``update``
applied to the error state (mean zero before each step): ``P = F P F^T + Q``, and the
update ``K = P H^T S^-1``, ``S = H P H^T + R``, ``dx = K r`` with filterpy's Joseph form
``P = (I - K H) P (I - K H)^T + K R K^T`` written as the value it has for this optimal
gain, ``P - K S K^T = P - P H^T K^T`` (one product instead of five; symmetrized after).
It is written out here (same formulas, in numpy) because filterpy's generic versions
cost more in Python overhead than the 27-dimensional arithmetic itself; ``S^-1`` is
applied by a Cholesky solve (LAPACK dposv) instead of an explicit inverse. Everything on
the manifold (the nominal propagation, the Jacobians, injecting the correction) is here
in numpy too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dposv

from robot_model import so3

N_LEGS = 4
DIM = 15 + 3 * N_LEGS  # 27
P_, V_, TH_, BA_, BG_ = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 15)


def c_slice(i: int) -> slice:
    """Error-state indices of contact point ``i``."""
    return slice(15 + 3 * i, 18 + 3 * i)


_EYE3 = np.eye(3)
_EYE = np.eye(DIM)


@dataclass(frozen=True)
class NominalState:
    """Nominal EKF state (see module doc): p, v (3,), R (3, 3), b_a, b_g (3,), c (4, 3)."""

    p: np.ndarray
    v: np.ndarray
    R: np.ndarray
    b_a: np.ndarray
    b_g: np.ndarray
    c: np.ndarray

    def boxplus(self, dx: np.ndarray) -> NominalState:
        """``x [+] dx`` for an error state dx (27,)."""
        return NominalState(
            self.p + dx[P_], self.v + dx[V_], so3.exp(dx[TH_]) @ self.R,
            self.b_a + dx[BA_], self.b_g + dx[BG_], self.c + dx[15:].reshape(N_LEGS, 3))

    def boxminus(self, other: NominalState) -> np.ndarray:
        """Error state (27,) ``dx`` with ``other [+] dx == self``."""
        return np.concatenate([
            self.p - other.p, self.v - other.v, so3.log(self.R @ other.R.T),
            self.b_a - other.b_a, self.b_g - other.b_g, (self.c - other.c).ravel()])


def contact_velocity(x: NominalState, gyro: np.ndarray, u: np.ndarray,
                     gyro_map: np.ndarray | None = None) -> np.ndarray:
    """Contact-point velocities (4, 3) W of the process model: ``R (u + G (w_m - b_g))``.

    Args:
        x: state (R, b_g used). gyro: (3,) IMU rate [rad/s].
        u: (4, 3) base-frame contact velocities from the joint rates [m/s].
        gyro_map: (4, 3, 3) G, their part per unit base rate [m/s per rad/s] (None: 0).
    """
    v_B = u if gyro_map is None else u + gyro_map @ (gyro - x.b_g)
    return v_B @ x.R.T


def propagate(x: NominalState, accel: np.ndarray, gyro: np.ndarray, u: np.ndarray,
              dt: float, gravity: np.ndarray,
              gyro_map: np.ndarray | None = None) -> NominalState:
    """Nominal process model (module doc). accel, gyro (3,) IMU frame; u (4, 3) and
    gyro_map (4, 3, 3) base frame (see :func:`contact_velocity`); dt [s]."""
    a = x.R @ (accel - x.b_a) + gravity
    R1 = x.R @ so3.exp((gyro - x.b_g) * dt)
    c1 = x.c + contact_velocity(x, gyro, u, gyro_map) * dt
    return NominalState(x.p + x.v * dt + 0.5 * dt * dt * a, x.v + a * dt, R1,
                        x.b_a.copy(), x.b_g.copy(), c1)


def process_jacobian(x: NominalState, accel: np.ndarray, gyro: np.ndarray,
                     dt: float, u: np.ndarray | None = None,
                     gyro_map: np.ndarray | None = None) -> np.ndarray:
    """Error-state transition F (27, 27) of :func:`propagate` at ``x`` (first order, exact
    in the sense of ``f(x [+] d) [-] f(x) = F d + O(|d|^2)``; u, gyro_map (base frame)
    as in :func:`propagate`, None: zero)."""
    phi = (gyro - x.b_g) * dt
    du_W = None if u is None else contact_velocity(x, gyro, u, gyro_map) * dt
    RG = None if u is None or gyro_map is None else np.matmul(x.R, gyro_map)
    th_bg = x.R @ so3.exp_and_left_jacobian(phi, -dt)[1]
    return _process_jacobian(x.R, x.R @ (accel - x.b_a), dt, du_W, RG, th_bg)


def _process_jacobian(R: np.ndarray, Ra: np.ndarray, dt: float, du_W: np.ndarray | None,
                      RG: np.ndarray | None, th_bg: np.ndarray,
                      out: np.ndarray | None = None) -> np.ndarray:
    """:func:`process_jacobian` from the terms it shares with the propagation: R (3, 3),
    Ra = R (accel - b_a) (3,), the contact displacements du_W = dt R v_B (4, 3) W (None:
    zero), RG = R G (4, 3, 3) (None: zero) and th_bg = -dt R exp(phi) Jr(phi) (3, 3).

    out: a (27, 27) array holding F's constant part (identity and zeros, as left by an
    earlier call) to overwrite with the state-dependent blocks; None: a new array."""
    F = _EYE.copy() if out is None else out
    if du_W is not None:
        # c+ = c + R v_B dt with R = exp(dtheta) R_hat: dc+ = -dt [R v_B]x dtheta, and
        # v_B = u + G (w - b_g): dc+ = -dt R G db_g. The skew blocks as one linear map.
        np.matmul(_SKEW_MAP, du_W.reshape(-1), out=F[15:, TH_])
    else:
        F[15:, TH_] = 0.0
    if du_W is not None and RG is not None:
        F[15:, BG_] = (-dt * RG).reshape(3 * N_LEGS, 3)  # (ufuncs into strided out= cost more)
    else:
        F[15:, BG_] = 0.0
    # Rows p, v; columns theta, b_a: [[-dt^2/2 [Ra]x, -dt^2/2 R], [-dt [Ra]x, -dt R]].
    x, y, z = Ra.tolist()
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
    SR = np.array([0.0, -z, y, r00, r01, r02, z, 0.0, -x, r10, r11, r12,
                   -y, x, 0.0, r20, r21, r22]).reshape(3, 6)  # [[Ra]x, R]
    coef, dt_eye = _dt_factors(dt)
    np.multiply(coef, SR, out=F[0:6, 6:12].reshape(2, 3, 6))
    F[P_, V_] = dt_eye
    F[TH_, BG_] = th_bg
    return F


_DT_FACTORS: dict[float, tuple[np.ndarray, np.ndarray]] = {}


def _dt_factors(dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(-dt^2/2, -dt) (2, 1, 1), broadcast over F's p and v rows, and dt I (3, 3);
    cached (read-only): dt is the same every tick."""
    f = _DT_FACTORS.get(dt)
    if f is None:
        if len(_DT_FACTORS) > 64:
            _DT_FACTORS.clear()
        f = _DT_FACTORS[dt] = (np.array([-0.5 * dt * dt, -dt])[:, None, None], dt * _EYE3)
        for a in f:
            a.setflags(write=False)
    return f


# -dt [w_i]x for the four contact points as one linear map (12, 3, 12) of dt w (12,):
# entry (3 i + r, c, 3 i + k) of [w]x = [[0, -w2, w1], [w2, 0, -w0], [-w1, w0, 0]].
_SKEW_MAP = np.zeros((3 * N_LEGS, 3, 3 * N_LEGS))
for _i in range(N_LEGS):
    for _r, _c, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):  # -dt [w]x = +dt w_k
        _SKEW_MAP[3 * _i + _r, _c, 3 * _i + _k] = 1.0
    for _r, _c, _k in ((0, 2, 1), (1, 0, 2), (2, 1, 0)):  # -dt [w]x = -dt w_k
        _SKEW_MAP[3 * _i + _r, _c, 3 * _i + _k] = -1.0
_SKEW_MAP.setflags(write=False)


def kinematic_measurement(x: NominalState) -> np.ndarray:
    """Predicted base->contact vectors (4, 3) in the base frame: ``R^T (c_i - p)``."""
    return (x.c - x.p) @ x.R  # row i: (c_i - p)^T R = (R^T (c_i - p))^T


def kinematic_jacobian(x: NominalState, legs: np.ndarray) -> np.ndarray:
    """H (3 k, 27) of :func:`kinematic_measurement` for the k leg indices ``legs``."""
    legs = np.asarray(legs)
    return _kinematic_jacobian(x.R, x.c[legs] - x.p, legs)


def _kinematic_jacobian(R: np.ndarray, w: np.ndarray, legs: np.ndarray) -> np.ndarray:
    """:func:`kinematic_jacobian` given R and w = c[legs] - p (k, 3).

    H = R^T [-I, 0, [w_i]x, 0, 0, (I in the column block of c_i)] per leg: the bracket
    (:func:`kinematic_jacobian_world`) and one product with R^T (exact for the +-I blocks;
    ~3x cheaper than block assignments)."""
    return (R.T @ _kinematic_jacobian_world(w, legs).reshape(-1, 3, DIM)).reshape(-1, DIM)


def _kinematic_jacobian_world(w: np.ndarray, legs: np.ndarray) -> np.ndarray:
    """G (3 k, 27) = ``[-I, 0, [w_i]x, 0, 0, (I in the column block of c_i)]`` per leg,
    w = c[legs] - p (k, 3): the Jacobian of the measurement rotated into W, ``R s_i =
    c_i - p``. For isotropic noise ``r I`` (rotation invariant) an update with it and the
    residual rotated into W is the same update: K = P H^T S^-1 and K H, K r do not change
    when H and r are multiplied by a rotation.

    A cached template with the constant blocks and the skew entries written at flat
    positions."""
    G0, pos, src, sign = _kinematic_template(legs)
    G = G0.copy()
    vals = w.take(src)
    vals *= sign
    G.reshape(-1)[pos] = vals
    return G.reshape(-1, DIM)


_KIN_TEMPLATES: dict[bytes, tuple[np.ndarray, ...]] = {}


def _kinematic_template(legs: np.ndarray) -> tuple[np.ndarray, ...]:
    """For leg indices (k,): the template (k, 3, 27), the flat positions of the entries
    +-w_j of [w_i]x in it, the flat indices j into w (k, 3) and the signs (cached)."""
    key = np.asarray(legs, dtype=np.int64).tobytes()
    entry = _KIN_TEMPLATES.get(key)
    if entry is None:
        k = len(legs)
        G = np.zeros((k, 3, DIM))
        for row, i in enumerate(np.asarray(legs).tolist()):
            G[row, :, P_] = -_EYE3
            G[row, :, c_slice(i)] = _EYE3
        # [w]x = [[0, -w2, w1], [w2, 0, -w0], [-w1, w0, 0]]: (row, column, j) of +w_j, -w_j
        plus, minus = ((0, 2, 1), (1, 0, 2), (2, 1, 0)), ((0, 1, 2), (1, 2, 0), (2, 0, 1))

        entries = [(r, c, j, s) for e, s in ((plus, 1.0), (minus, -1.0)) for r, c, j in e]
        pos = np.array([(3 * m + r) * DIM + 6 + c for m in range(k) for r, c, _, _ in entries])
        src = np.array([3 * m + j for m in range(k) for _, _, j, _ in entries])
        sign = np.array([s for _ in range(k) for _, _, _, s in entries])
        G.setflags(write=False)
        entry = _KIN_TEMPLATES[key] = (G, pos, src, sign)
    return entry


_SCALED_EYES: dict[tuple[int, float], np.ndarray] = {}


def _scaled_eye(m: int, r: float) -> np.ndarray:
    """``r I`` (m, m), cached (read-only): the update's noise is the same every tick."""
    key = (m, float(r))
    eye = _SCALED_EYES.get(key)
    if eye is None:
        if len(_SCALED_EYES) > 64:
            _SCALED_EYES.clear()
        eye = _SCALED_EYES[key] = r * np.eye(m)
        eye.setflags(write=False)
    return eye


def _symmetrized(P: np.ndarray) -> np.ndarray:
    """(P + P^T) / 2 of P (27, 27) (a new array; P + P^T in place would need numpy's
    overlap buffer, which costs more)."""
    S = P + P.T
    S *= 0.5
    return S


def _det3(R: np.ndarray) -> float:
    (a, b, c), (d, e, f), (g, h, i) = R.tolist()
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


class ErrorStateEkf:
    """The filter: nominal state ``x`` and error covariance ``P`` (27, 27).

    Args:
        x0: initial nominal state.
        P0: initial error covariance (27, 27), symmetric positive definite.
    """

    def __init__(self, x0: NominalState, P0: np.ndarray) -> None:
        self.x = x0
        self.P = np.array(P0, dtype=float)
        self._F = _EYE.copy()  # F's constant part stays; predict rewrites the rest

    def predict(self, accel: np.ndarray, gyro: np.ndarray, u: np.ndarray, dt: float,
                gravity: np.ndarray, Q: np.ndarray, gyro_map: np.ndarray | None = None,
                symmetrize: bool = True) -> None:
        """Propagate by dt [s] (:func:`propagate`, :func:`process_jacobian`) with the IMU
        sample (3,) each and the discrete process noise Q (27, 27).

        Args:
            u: (4, 3) base-frame contact velocities at the current rate estimate
                ``gyro - b_g`` (what :func:`contact_velocity` rotates into W: ``u + G
                (gyro - b_g)`` in :func:`propagate`'s terms) [m/s].
            gyro_map: (4, 3, 3) G, their derivative in that rate (None: zero).
            symmetrize: False leaves ``F P F^T + Q`` with its round-off asymmetry, for an
                :meth:`update` that follows (it symmetrizes its result).
        """
        # propagate and process_jacobian, sharing their terms.
        x = self.x
        R = x.R
        # R1 = R exp(phi) and F's theta-b_g block -dt R exp(phi) Jr(phi): one product.
        RZ = R @ so3.exp_and_left_jacobian((gyro - x.b_g) * dt, -dt)
        du_W = u @ R.T
        du_W *= dt
        RG = None if gyro_map is None else np.matmul(R, gyro_map)
        # The 3-vectors in Python floats (numpy's per-call cost would be most of the time).
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
        fx, fy, fz = (accel - x.b_a).tolist()
        Ra = np.array([r00 * fx + r01 * fy + r02 * fz, r10 * fx + r11 * fy + r12 * fz,
                       r20 * fx + r21 * fy + r22 * fz])
        F = _process_jacobian(R, Ra, dt, du_W, RG, RZ[1], self._F)
        ax, ay, az = (Ra + gravity).tolist()
        (px, py, pz), (vx, vy, vz) = x.p.tolist(), x.v.tolist()
        h = 0.5 * dt * dt
        # The biases are shared with the previous state: state arrays are never
        # modified in place.
        self.x = NominalState(
            np.array([px + vx * dt + h * ax, py + vy * dt + h * ay, pz + vz * dt + h * az]),
            np.array([vx + ax * dt, vy + ay * dt, vz + az * dt]), RZ[0], x.b_a, x.b_g,
            x.c + du_W)
        P = F @ self.P @ F.T
        P += Q
        self.P = _symmetrized(P) if symmetrize else P

    def update(self, residual: np.ndarray, H: np.ndarray,
               Rn: np.ndarray | float) -> np.ndarray:
        """Update with the residual z - h(x) (m,), H (m, 27) and the noise covariance Rn
        (m, m), or a float r for ``r I``; returns dx."""
        P = self.P
        PHt = P @ H.T
        S = H @ PHt
        S += _scaled_eye(S.shape[0], Rn) if isinstance(Rn, (int, float)) else Rn
        _, Kt, info = dposv(S, PHt.T)  # S K^T = H P (S s.p.d.)
        if info != 0:
            Kt = np.linalg.solve(S, PHt.T)
        dx = residual @ Kt  # K r
        # (I - K H) P (I - K H)^T + K R K^T (Joseph) equals P - K S K^T = P - P H^T K^T
        # for this (optimal) gain; the latter is one product instead of five.
        P = P - PHt @ Kt
        self.P = _symmetrized(P)
        # x [+] dx (NominalState.boxplus), re-orthonormalizing R once it drifts; the
        # 3-vectors in Python floats (numpy's per-call cost would be most of the time).
        x = self.x
        d = dx.tolist()
        R = so3.exp(d[6:9]) @ x.R
        if abs(_det3(R) - 1.0) > 1e-9:
            R = so3.orthonormalize(R)
        (px, py, pz), (vx, vy, vz) = x.p.tolist(), x.v.tolist()
        (ax, ay, az), (gx, gy, gz) = x.b_a.tolist(), x.b_g.tolist()
        self.x = NominalState(
            np.array([px + d[0], py + d[1], pz + d[2]]), np.array([vx + d[3], vy + d[4], vz + d[5]]),
            R, np.array([ax + d[9], ay + d[10], az + d[11]]),
            np.array([gx + d[12], gy + d[13], gz + d[14]]), x.c + dx[15:].reshape(N_LEGS, 3))
        return dx

    def reset_contact(self, i: int, point: np.ndarray, std_m: float) -> None:
        """Re-initialize contact point i at ``point`` (3,) W: drop its correlations and
        give it the variance ``std_m**2`` per axis (touch-down, or a leg in the air)."""
        c = self.x.c.copy()
        c[i] = point
        self.x = NominalState(self.x.p, self.x.v, self.x.R, self.x.b_a, self.x.b_g, c)
        s = c_slice(i)
        self.P[s, :] = 0.0
        self.P[:, s] = 0.0
        self.P[s, s] = std_m * std_m * np.eye(3)
