"""Online gait sequence generation from kinematic leg utilities (Bjelonic 2021, sec. 5.5.2).

Non-steerable wheels roll only along their rolling direction. While the base drives
straight, each wheel rolls with its hip and stays where it touched down relative to
the base; when the base yaws (or a wheel is held back), the wheel is dragged away
from its hip and the leg runs out of reach. Each leg therefore carries a *kinematic
utility* u_i(t) in [0, 1] (eq. 5.7, rebuilt from the prose; the extracted text lost
the typesetting):

    u_i(t) = 1 - sqrt( (pi_par(e_i) / lambda_par)^2 + (pi_perp(e_i) / lambda_perp)^2 ),

clipped to [0, 1], where e_i is the position error of the wheel's contact point
relative to its reference foothold in the plan frame, pi_par / pi_perp its
projections along / lateral to the rolling direction, and lambda_par / lambda_perp
the half-axes of the ellipse, set by the leg's kinematic reach. u = 1 at the foothold,
0 on the ellipse (the workspace limit) and beyond.

Gait timings (thesis' three layers, evaluated over a horizon T):

1. utility generation: u_i(t_k) for every leg over the horizon samples t_k;
2. utility check: the first t* where a leg in contact has u_i < u_bar starts a swing
   of constant duration at t*; the leg with the lowest utility goes first;
3. neighbouring legs check: a leg may not lift off while a neighbour (same side or
   same end: LF's are RF and LH) swings or touched down less than ``settle_s`` ago;
   it is postponed until then. Only diagonal pairs can swing together, so the
   sequences are pure driving, hybrid static gaits and hybrid trots.

At touch-down the leg lands on its nominal foothold under the hip, so its error
restarts at zero. (The thesis measures from the actual touch-down point r_BD_i; we
measure from the nominal foothold the swing aims at, so a missed foothold counts
against the utility instead of being forgiven.)

Frames. The plan frame P is the base's yaw frame on the terrain: origin at the base,
x forward (heading), y left, z along the terrain normal. Contact offsets are wheel
contact points minus the base position, in P, [m]. ANYmal's HAA axis is the base x
axis, so every wheel's axis stays in the base y-z plane and its rolling direction on
level ground is P's x axis for all joint positions; the generator uses that.

Parameter values (see :func:`derive_leg_reach`, checked against the robot description
by the tests):

* nominal footholds: stance contact points relative to the base, (+-0.362, +-0.301) m;
* lambda_par = 0.28 m, lambda_perp = 0.17 m: how far the contact point of a wheel can
  move from its stance position at the stand height (0.619 m, base level) before a
  joint leaves its range or the knee comes within 0.5 rad of its straight
  (singular) angle: along x 0.284 m both ways (the leg stretches; the stance wheel
  is 2 mm ahead of the HFE), along y 0.172 m outward (the leg stretches; HAA stays
  inside its range) and 0.26 m inward (then the wheel enters a strip one wheel width
  wide around the body's mid-plane). Each half-axis takes the smaller side, rounded
  down. The 0.5 rad knee margin is our choice: at the stance the knee is
  bent 1.12 rad from straight, and at 0.5 rad the leg keeps about half the stance's
  along-leg manipulability (sin 0.5 / sin 1.12 = 0.53);
* u_bar = 0.6 (the thesis gives no value): a front leg of a robot yawing at
  0.5 rad/s drifts laterally at 0.5 * 0.362 = 0.18 m/s, i.e. loses 1.06 of utility
  per second; a leg blocked by a neighbour waits up to one swing plus the settle
  time (0.475 s) and loses 0.50 meanwhile, so u_bar = 0.6 keeps it inside its
  workspace with a 0.1 (17 mm) margin;
* swing duration 0.425 s: the library trot's (0.85 s stride, duty factor 0.5);
* settle 0.05 s: the time a neighbour must have been back on the ground before a
  leg unloads (our choice: a few control ticks for the contact force to build up).

Everything here is pure and deterministic: time comes in with the inputs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from motion.gait import gait_by_name
from rwlink.config import positive, positive_fields
from rwlink.errors import ConfigError

LEGS: tuple[str, ...] = ("LF", "RF", "LH", "RH")
N_LEGS = len(LEGS)

# Neighbours (thesis, footnote 3): same side and same end. Diagonals are not neighbours.
NEIGHBOURS: tuple[tuple[int, int], ...] = ((1, 2), (0, 3), (0, 3), (1, 2))

# Stance contact points relative to the base in P [m], LF, RF, LH, RH (from the
# description at q_stand_pin(); see nominal_offsets_from_description()).
NOMINAL_OFFSETS_P: tuple[tuple[float, float], ...] = (
    (0.3621, 0.3012),
    (0.3621, -0.3012),
    (-0.3621, 0.3012),
    (-0.3621, -0.3012),
)
HALF_AXIS_ALONG_M = 0.28  # lambda_par [m], from derive_leg_reach()
HALF_AXIS_LATERAL_M = 0.17  # lambda_perp [m], from derive_leg_reach()
UTILITY_THRESHOLD = 0.6  # u_bar [-]
KNEE_MARGIN_RAD = 0.5  # closest the knee may come to straight in the reach analysis [rad]
SWING_DURATION_S = float(gait_by_name("trot").swing_duration_s[0])  # 0.425 s
SETTLE_S = 0.05

# Times closer than this count as equal: horizon samples are computed in floating point.
_TIME_EPS_S = 1e-9
_ROLLING_DIR_P = np.array([1.0, 0.0])


# --- utility (eq. 5.7) ---------------------------------------------------------------------


def kinematic_utility(
    error_P: np.ndarray,
    half_axis_along_m: float,
    half_axis_lateral_m: float,
    rolling_dir_P: np.ndarray = _ROLLING_DIR_P,
) -> np.ndarray:
    """Kinematic leg utility (eq. 5.7): 1 at the foothold, 0 on the reach ellipse and beyond.

    Args:
        error_P: contact point minus its reference foothold in the plan frame [m],
            shape (..., 2) or (..., 3) (the normal component is ignored).
        half_axis_along_m: lambda_par, ellipse half-axis along the rolling direction [m], > 0.
        half_axis_lateral_m: lambda_perp, half-axis lateral to it [m], > 0.
        rolling_dir_P: rolling direction in the plan frame, shape (2,) or broadcastable
            to (..., 2); need not be unit.

    Returns:
        Utilities in [0, 1], shape (...,).
    """
    positive("kinematic_utility", "half_axis_along_m", half_axis_along_m)
    positive("kinematic_utility", "half_axis_lateral_m", half_axis_lateral_m)
    e = np.asarray(error_P, dtype=float)[..., :2]
    d = np.asarray(rolling_dir_P, dtype=float)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    along = e[..., 0] * d[..., 0] + e[..., 1] * d[..., 1]
    lateral = e[..., 1] * d[..., 0] - e[..., 0] * d[..., 1]
    r = np.hypot(along / half_axis_along_m, lateral / half_axis_lateral_m)
    return np.clip(1.0 - r, 0.0, 1.0)


# --- parameters and state -------------------------------------------------------------------


@dataclass(frozen=True)
class GaitGenerationParams:
    """Parameters of the gait sequence generator (values and sources: module docstring).

    half_axis_along_m: lambda_par [m], > 0.
    half_axis_lateral_m: lambda_perp [m], > 0.
    utility_threshold: u_bar in (0, 1): a leg in contact lifts off once u < u_bar.
    swing_duration_s: constant swing duration [s], > 0.
    settle_s: a neighbour must have been in contact this long before a leg lifts off [s], >= 0.
    horizon_s: planning horizon T [s], >= dt_s.
    dt_s: horizon sampling step [s], > 0.
    nominal_offsets_P: (4, 2) nominal footholds (under the hips) relative to the base in P [m].
    """

    half_axis_along_m: float = HALF_AXIS_ALONG_M
    half_axis_lateral_m: float = HALF_AXIS_LATERAL_M
    utility_threshold: float = UTILITY_THRESHOLD
    swing_duration_s: float = SWING_DURATION_S
    settle_s: float = SETTLE_S
    horizon_s: float = 1.0
    dt_s: float = 0.02
    nominal_offsets_P: tuple[tuple[float, float], ...] = NOMINAL_OFFSETS_P

    def __post_init__(self) -> None:
        def bad(key: str, value: object, rule: str) -> ConfigError:
            return ConfigError(f"GaitGenerationParams.{key}={value!r} {rule}")

        positive_fields(self, "half_axis_along_m", "half_axis_lateral_m", "swing_duration_s", "dt_s")
        u = self.utility_threshold
        if not (math.isfinite(u) and 0.0 < u < 1.0):
            raise bad("utility_threshold", u, "must lie in (0, 1)")
        positive_fields(self, "settle_s", allow_zero=True)
        if not (math.isfinite(self.horizon_s) and self.horizon_s >= self.dt_s):
            raise bad("horizon_s", self.horizon_s, f"must be finite and >= dt_s={self.dt_s}")
        nom = np.asarray(self.nominal_offsets_P, dtype=float)
        if nom.shape != (N_LEGS, 2) or not np.isfinite(nom).all():
            raise bad(
                "nominal_offsets_P",
                self.nominal_offsets_P,
                f"must be 4 finite (x, y) pairs ({', '.join(LEGS)})",
            )
        object.__setattr__(self, "nominal_offsets_P", tuple(map(tuple, nom.tolist())))

    @property
    def nominal_P(self) -> np.ndarray:
        """(4, 2) nominal footholds relative to the base in P [m]."""
        return np.asarray(self.nominal_offsets_P)

    @property
    def n_horizon(self) -> int:
        """Number of horizon samples t_k = t0 + k dt_s, k = 0 .. n-1 (covers horizon_s)."""
        return int(math.floor(self.horizon_s / self.dt_s + 1e-9)) + 1


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class GaitState:
    """Committed swings: leg i swings on [liftoff_s[i], touchdown_s[i]).

    liftoff_s: (4,) last lift-off time [s], -inf if the leg never lifted off.
    touchdown_s: (4,) end of that swing [s] (in the future while it swings), -inf if none.
    """

    liftoff_s: np.ndarray = field(default_factory=lambda: _frozen(np.full(N_LEGS, -np.inf)))
    touchdown_s: np.ndarray = field(default_factory=lambda: _frozen(np.full(N_LEGS, -np.inf)))

    def swinging(self, t_s: float) -> np.ndarray:
        """(4,) bool: legs in swing at t_s."""
        return (self.liftoff_s <= t_s + _TIME_EPS_S) & (t_s < self.touchdown_s - _TIME_EPS_S)


@dataclass(frozen=True, eq=False)
class ContactSequence:
    """Contact plan over the horizon t_k = t0 + k dt, k = 0 .. N-1.

    times_s: (N,) sample times [s].
    contact: (N, 4) bool, True = in contact.
    utility: (N, 4) predicted utilities [-]; NaN while a leg swings (undefined in the air).
    liftoff_s: (4,) first lift-off planned at or after t0 [s], +inf if none in the horizon.
    """

    times_s: np.ndarray
    contact: np.ndarray
    utility: np.ndarray
    liftoff_s: np.ndarray


@dataclass(frozen=True, eq=False)
class GaitDecision:
    """What the generator decided at one instant.

    contact: (4,) bool, in contact now.
    utilities: (4,) utility of the measured contact points now (all legs) [-].
    swing_until_s: (4,) touch-down time of the current swing, or of the last one for legs
        in contact (-inf if the leg never swung) [s].
    sequence: the horizon plan this decision was taken from.
    state: the state to pass to the next call.
    """

    contact: np.ndarray
    utilities: np.ndarray
    swing_until_s: np.ndarray
    sequence: ContactSequence
    state: GaitState


# --- prediction -----------------------------------------------------------------------------


def extrapolate_offsets(offsets_P: np.ndarray, twist_P: np.ndarray, times_s: np.ndarray) -> np.ndarray:
    """Contact offsets of rolling wheels under a constant base twist.

    A wheel in contact rolls along P's x axis at the speed of the base point it sits
    under and cannot slide sideways, so in the base frame its offset p obeys
    dp/dt = -(I - e e^T)(v + w x p) with e = x: x stays put and
    y(t) = y(0) - (v_y + w_z x) t (exact for a constant twist).

    Args:
        offsets_P: (4, 2) or (4, 3) contact points relative to the base in P now [m].
        twist_P: (3,) base twist (v_x [m/s], v_y [m/s], w_z [rad/s]) in P.
        times_s: (N,) times from now [s].

    Returns:
        (N, 4, 2) predicted offsets [m].
    """
    p = np.asarray(offsets_P, dtype=float)[:, :2]
    # v_x drops out: the wheels roll with their hips, forward speed moves none relative to the base.
    _vx, vy, wz = np.asarray(twist_P, dtype=float)
    t = np.asarray(times_s, dtype=float)[:, None]
    out = np.broadcast_to(p, (t.shape[0], N_LEGS, 2)).copy()
    out[:, :, 1] -= (vy + wz * p[:, 0]) * t
    return out


def plan_frame_offsets(contacts_W: np.ndarray, base_pos_W: np.ndarray, base_yaw_rad: float) -> np.ndarray:
    """Wheel contact points (world) -> offsets relative to the base in the plan frame.

    Args:
        contacts_W: (4, 3) contact points in world [m] (e.g. ``wheel_contacts_pin``).
        base_pos_W: (3,) base position in world [m].
        base_yaw_rad: base heading [rad].

    Returns:
        (4, 2) offsets in P [m] (level terrain: P is the yaw frame).
    """
    d = np.asarray(contacts_W, dtype=float)[:, :2] - np.asarray(base_pos_W, dtype=float)[:2]
    c, s = math.cos(base_yaw_rad), math.sin(base_yaw_rad)
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)


# --- planning (pure) ------------------------------------------------------------------------


def plan_sequence(
    params: GaitGenerationParams,
    state: GaitState,
    t0_s: float,
    predicted_offsets_P: np.ndarray,
) -> ContactSequence:
    """Lift-off and touch-down timings over the horizon (the thesis' three layers).

    Marches through the horizon samples; at each one, legs in contact whose utility
    is below the threshold are tried lowest utility first, and each lifts off unless a
    neighbour swings or touched down less than ``settle_s`` ago (then it is retried at
    the next sample: postponed). A leg that touches down at t_td lands on its nominal
    foothold, so from then on its error is its predicted displacement since t_td
    (the drift of a rolling wheel does not depend on where it landed).

    Args:
        params: generator parameters.
        state: swings committed before t0 (ongoing ones are kept).
        t0_s: time of the first sample [s].
        predicted_offsets_P: (N, 4, 2|3) contact points relative to the base in P at
            t0 + k dt_s, as if every wheel stayed in contact and rolled (from a planner,
            or :func:`extrapolate_offsets`) [m].

    Returns:
        The contact sequence over the N samples.
    """
    P = np.asarray(predicted_offsets_P, dtype=float)[..., :2]
    if P.ndim != 3 or P.shape[1:] != (N_LEGS, 2):
        raise ValueError(f"predicted_offsets_P must be (N, 4, 2|3), got {np.shape(predicted_offsets_P)}")
    n = P.shape[0]
    times = t0_s + params.dt_s * np.arange(n)
    liftoff = np.array(state.liftoff_s, dtype=float)
    touchdown = np.array(state.touchdown_s, dtype=float)
    anchor = params.nominal_P.copy()  # P-offset at which each leg's error is zero
    pending = touchdown > t0_s + _TIME_EPS_S  # swings whose touch-down re-anchors the leg
    first_liftoff = np.full(N_LEGS, np.inf)
    contact = np.ones((n, N_LEGS), dtype=bool)
    utility = np.full((n, N_LEGS), np.nan)
    for k, t in enumerate(times):
        swinging = (liftoff <= t + _TIME_EPS_S) & (t < touchdown - _TIME_EPS_S)
        # Touch-downs inside the horizon: the wheel lands on its foothold now.
        landed = pending & ~swinging
        anchor[landed] = P[k, landed]
        pending &= swinging
        u = kinematic_utility(P[k] - anchor, params.half_axis_along_m, params.half_axis_lateral_m)
        for i in np.argsort(np.where(swinging, np.inf, u), kind="stable"):
            if swinging[i] or u[i] >= params.utility_threshold:
                continue
            blocked = any(
                swinging[j] or t < touchdown[j] + params.settle_s - _TIME_EPS_S for j in NEIGHBOURS[i]
            )
            if blocked:
                continue  # postponed: retried at the next sample
            liftoff[i], touchdown[i] = t, t + params.swing_duration_s
            swinging[i] = pending[i] = True
            first_liftoff[i] = min(first_liftoff[i], t)
        contact[k] = ~swinging
        utility[k] = np.where(swinging, np.nan, u)
    return ContactSequence(times, contact, utility, first_liftoff)


def gait_step(
    params: GaitGenerationParams,
    state: GaitState,
    t_s: float,
    offsets_P: np.ndarray,
    twist_P: np.ndarray,
    predicted_offsets_P: np.ndarray | None = None,
) -> GaitDecision:
    """One online decision: plan the horizon, commit the lift-offs planned for now.

    Args:
        params: generator parameters.
        state: state returned by the previous call (``GaitState()`` at start).
        t_s: current time [s] (sim time).
        offsets_P: (4, 2|3) measured contact points relative to the base in P [m].
        twist_P: (3,) commanded base twist (v_x, v_y [m/s], w_z [rad/s]) in P, used to
            extrapolate the wheels when no prediction is given.
        predicted_offsets_P: optional (N, 4, 2|3) planner prediction from t_s on
            (sample 0 = now); replaces the extrapolation.

    Returns:
        The decision, including the next state. Only lift-offs at t_s are committed;
        later ones are re-planned at the next call (receding horizon).
    """
    offsets = np.asarray(offsets_P, dtype=float)[:, :2]
    if offsets.shape != (N_LEGS, 2):
        raise ValueError(f"offsets_P must be (4, 2|3), got {np.shape(offsets_P)}")
    if predicted_offsets_P is None:
        predicted_offsets_P = extrapolate_offsets(offsets, twist_P, params.dt_s * np.arange(params.n_horizon))
    seq = plan_sequence(params, state, t_s, predicted_offsets_P)
    now = np.abs(seq.liftoff_s - t_s) <= _TIME_EPS_S
    liftoff = np.where(now, t_s, state.liftoff_s)
    touchdown = np.where(now, t_s + params.swing_duration_s, state.touchdown_s)
    new_state = GaitState(_frozen(liftoff), _frozen(touchdown))
    u = kinematic_utility(offsets - params.nominal_P, params.half_axis_along_m, params.half_axis_lateral_m)
    return GaitDecision(
        contact=~new_state.swinging(t_s),
        utilities=u,
        swing_until_s=_frozen(touchdown),
        sequence=seq,
        state=new_state,
    )


class GaitGenerator:
    """Thin stateful shell around :func:`gait_step` (the state is a frozen record)."""

    def __init__(self, params: GaitGenerationParams | None = None) -> None:
        self.params = params if params is not None else GaitGenerationParams()
        self.state = GaitState()

    def step(
        self,
        t_s: float,
        offsets_P: np.ndarray,
        twist_P: np.ndarray,
        predicted_offsets_P: np.ndarray | None = None,
    ) -> GaitDecision:
        """See :func:`gait_step`; keeps the returned state."""
        d = gait_step(self.params, self.state, t_s, offsets_P, twist_P, predicted_offsets_P)
        self.state = d.state
        return d

    def sequence(self, t_s: float, predicted_offsets_P: np.ndarray) -> np.ndarray:
        """(N, 4) bool contact plan for the MPC horizon from the current state (nothing committed)."""
        return plan_sequence(self.params, self.state, t_s, predicted_offsets_P).contact


# --- parameters from the robot description --------------------------------------------------


@dataclass(frozen=True)
class LegReach:
    """Reach of the wheel contact points at the stand height, from the stance [m].

    forward_m, backward_m: along the rolling direction (P's x), min over legs.
    outward_m, inward_m: lateral (P's y) away from / towards the body, min over legs.
    """

    forward_m: float
    backward_m: float
    outward_m: float
    inward_m: float

    @property
    def half_axis_along_m(self) -> float:
        """lambda_par: the smaller of the two rolling-direction reaches [m]."""
        return min(self.forward_m, self.backward_m)

    @property
    def half_axis_lateral_m(self) -> float:
        """lambda_perp: the smaller of the two lateral reaches [m]."""
        return min(self.outward_m, self.inward_m)


def nominal_offsets_from_description(desc=None) -> np.ndarray:
    """(4, 2) stance contact points relative to the base [m] (level base, yaw 0)."""
    import pinocchio as pin

    from robot_model.robot import load_description, pin_model, wheel_contacts_pin

    desc = desc if desc is not None else load_description()
    model = pin_model(desc.wheel)
    data = model.createData()
    q = desc.q_stand_pin()
    pin.framesForwardKinematics(model, data, q)
    return wheel_contacts_pin(model, data, desc)[:, :2] - q[:2]


def derive_leg_reach(desc=None, knee_margin_rad: float = KNEE_MARGIN_RAD, step_m: float = 0.002) -> LegReach:
    """How far each wheel's contact point can move from the stance at the stand height.

    For each leg and each direction (+-x, +-y in P) the contact point is moved in
    ``step_m`` increments along the ground (z = 0, base level at the stand height,
    other coordinate held), solving the leg's 3-joint inverse kinematics by Newton's
    method from the previous solution, until it fails or a joint leaves its URDF
    range, the knee comes within ``knee_margin_rad`` of its straight angle (or bends
    through it), or (inward) the wheel reaches the strip one wheel width wide around
    the body's mid-plane. The reach is the last feasible displacement, to ``step_m``.

    Args:
        desc: robot description (default: ``load_description()``).
        knee_margin_rad: smallest allowed knee bend from straight [rad].
        step_m: march increment [m].

    Returns:
        The reach, minimum over the four legs.
    """
    import pinocchio as pin

    from robot_model import wheel_contact_from_pose
    from robot_model.robot import load_description, pin_model

    desc = desc if desc is not None else load_description()
    model = pin_model(desc.wheel)
    data = model.createData()
    q0 = desc.q_stand_pin()
    reach = {"forward": np.inf, "backward": np.inf, "outward": np.inf, "inward": np.inf}
    for leg_i, leg in enumerate(LEGS):
        sl = slice(7 + 4 * leg_i, 7 + 4 * leg_i + 3)
        fid = model.getFrameId(f"{leg}_wheel_center")
        hfe_id = model.getJointId(f"{leg}_HFE")
        lo = desc.position_lower[4 * leg_i : 4 * leg_i + 3]
        hi = desc.position_upper[4 * leg_i : 4 * leg_i + 3]

        def fk(ql: np.ndarray, sl=sl, fid=fid, hfe_id=hfe_id, leg_i=leg_i) -> tuple[np.ndarray, float]:
            q = q0.copy()
            q[sl] = ql
            pin.framesForwardKinematics(model, data, q)
            m = data.oMf[fid]
            c = wheel_contact_from_pose(
                m.translation, m.rotation, desc.wheel_axes_local[leg_i], desc.wheel.radius_m
            )
            ext = float(np.linalg.norm(m.translation - data.oMi[hfe_id].translation))
            return c, ext

        # Straight-knee angle: the KFE that maximises the hip-to-wheel distance.
        ql0 = q0[sl].copy()
        kfe = np.linspace(-math.pi, math.pi, 721)
        ext = [fk(np.array([0.0, ql0[1], k]))[1] for k in kfe]
        k_straight = float(kfe[int(np.argmax(ext))])
        bend_sign = math.copysign(1.0, ql0[2] - k_straight)
        c0 = fk(ql0)[0]
        side = math.copysign(1.0, c0[1] - q0[1])

        def solve(target: np.ndarray, qs: np.ndarray, fk=fk) -> np.ndarray | None:
            ql = qs.copy()
            for _ in range(30):
                c, _ext = fk(ql)
                r = c - target
                if np.linalg.norm(r) < 1e-10:
                    return ql
                J = np.empty((3, 3))
                for j in range(3):
                    dq = ql.copy()
                    dq[j] += 1e-7
                    J[:, j] = (fk(dq)[0] - c) / 1e-7
                try:
                    ql = ql - np.linalg.solve(J, r)
                except np.linalg.LinAlgError:
                    return None
            return None

        for name, direction in (
            ("forward", (1, 0)),
            ("backward", (-1, 0)),
            ("outward", (0, side)),
            ("inward", (0, -side)),
        ):
            dvec = np.array([*direction, 0.0])
            qs, s = ql0, 0.0
            while s < 1.0:
                target = c0 + (s + step_m) * dvec
                ql = solve(target, qs)
                if ql is None:
                    break
                bend = bend_sign * (ql[2] - k_straight)
                inside_body = side * (target[1] - q0[1]) < desc.wheel.width_m
                if bend < knee_margin_rad or (ql < lo).any() or (ql > hi).any() or inside_body:
                    break
                qs, s = ql, s + step_m
            reach[name] = min(reach[name], s)
    return LegReach(reach["forward"], reach["backward"], reach["outward"], reach["inward"])
