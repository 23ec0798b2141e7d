"""The blind step-up hold: what the locomotion loop does while a leg steps.

While the plan carries a swing apex (the planner's step reflex is stepping a leg held
back by a riser), or for a moment after the loop itself feels a grounded wheel stall,
the base reference is brought to a stop along the heading and the legs that stay down
are held where they stand, the base moved over their support; swinging wheels felt in
contact are held back off the riser's face; stepping swings rise first and move on
only once up. :class:`StepHold` owns that state; ``LocomotionCore`` keeps one and hands
it each tick's tracked plan reference. The parameters are ``LocomotionParams``'
(mission keys ``controller.locomotion.*``).

Units SI (m, s, m/s, m/s^2, N); W is the world frame. Arrays per leg are (4,) or
(4, 3), legs in the order LF, RF, LH, RH; qp (23,), vp (22,) the Pinocchio state;
normal (3,) the terrain normal, W.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from controller.stall import StallDetector, wheel_rolling_speed
from controller.wbc import StanceGeometry
from controller.wbc.references import WbcReference
from estimator import EstimatorOutput
from robot_model.so3 import rot_from_wxyz

if TYPE_CHECKING:
    from controller.config import LocomotionParams
    from controller.plan_tracking import PlanTracker


class StepHold:
    """The step-hold state and the reference shaping it does (see the module docstring).

    Args:
        params: the loop's parameters; the hold reads stumble_retreat_m, step_over_m,
            brake_mps2, brake_hind_mps2, stall_brake, stall_brake_s, hold_own_reference,
            shift_speed_mps, support_margin_m and stall_retreat_m.
        geometry: the stance geometry (each leg's nominal contact offset, base frame).
        wheel_radius_m: for the stall detector's rolling speed [m].

    ``tracker`` (the loop's plan tracker: wheel centres and contact points from qp) is
    set by the loop once it tracks a plan; the reference shaping needs it.
    """

    def __init__(self, params: LocomotionParams, geometry: StanceGeometry,
                 wheel_radius_m: float) -> None:
        self.params = params
        self.geometry = geometry
        self.wheel_radius_m = wheel_radius_m
        self.tracker: PlanTracker | None = None
        self._was_planned = np.ones(4, dtype=bool)
        self._lift_t = np.full(4, np.nan)  # lift-off sim time of each swing [s]
        self._lift_p = np.zeros((4, 3))  # wheel centre at lift-off, W [m]
        self._advanced = np.zeros(4, dtype=bool)  # stepping swing over the edge
        self._hold_pos: np.ndarray | None = None  # where the base waits while legs step, W [m]
        self._hold_v = 0.0  # its speed along the heading while it brakes [m/s]
        self._brake_a = 0.0  # its deceleration [m/s^2]
        self._shift_to: np.ndarray | None = None  # (2,) where the base waits for a step, W
        self._shift_leg: int | None = None
        self._stalled_legs = np.zeros(4, dtype=bool)  # felt stalled since the hold began
        self._backed_m = 0.0  # how far the held robot has rolled back off the riser [m]
        self._hold_cp: np.ndarray | None = None  # (4, 3) held contact points, W [m]
        self._hold_from = np.zeros(3)  # the base's hold place the held points are relative to
        self._brake_until_s = -math.inf  # a wheel stalled: the base stops until then [s]
        self.stalls = 0  # ticks on which a grounded wheel was judged stalled
        #: (4,) bool: ground legs whose wheel reference this tick is their held place on
        #: the ground (``held``); the loop does not send them reaching down when felt in
        #: the air.
        self.held_ground = np.zeros(4, dtype=bool)
        self._landed = np.ones(4, dtype=bool)  # felt down since its last lift-off
        self._stall = StallDetector(params.stall) if params.stall_brake else None

    def apply(self, own: WbcReference, ref: WbcReference, planned: np.ndarray, mpc,  # noqa: ANN001
              t_s: float, dt_s: float, dq: np.ndarray, est: EstimatorOutput, qp: np.ndarray,
              vp: np.ndarray, normal: np.ndarray) -> WbcReference:
        """The tracked plan's reference ``ref`` shaped for stepping; the hold is let go
        once nothing steps or brakes. own: the loop's own reference (the held base's,
        with hold_own_reference); planned (4,) bool: the plan's contacts; mpc: the plan
        tracked (planner.mpc.MpcPlan); dq (16,) joint rates."""
        p = self.params
        self.held_ground = np.zeros(4, dtype=bool)
        felt = np.asarray(est.contact, dtype=bool)
        stepping = getattr(mpc, "swing_apex_m", None) is not None  # (a step reflex)
        if p.stall_brake and self.stalled(dt_s, dq, est, qp, planned, normal):
            self._brake_until_s = t_s + p.stall_brake_s
        if stepping or t_s < self._brake_until_s:
            if p.hold_own_reference:
                ref = self.held(own, ref, planned, qp, vp, normal, dt_s, mpc, t_s, felt)
            else:
                ref = self.stopped_along_heading(ref, qp, vp, normal, dt_s)
        else:
            self._hold_pos = self._hold_cp = self._shift_to = self._shift_leg = None
            self._stalled_legs[:] = False
            self._backed_m = 0.0
        if stepping:
            ref = self.with_stumble(ref, ~planned & felt & ~self._advanced, qp, normal)
        return self.with_step_swing(ref, mpc, t_s, planned, felt, qp, normal)

    def stalled(self, dt_s: float, dq: np.ndarray, est: EstimatorOutput, qp: np.ndarray,
                planned: np.ndarray, normal: np.ndarray) -> bool:
        """Whether a wheel planned and felt on the ground has stalled (controller.stall)."""
        n, _, h = _heading(qp, normal)
        rolling = wheel_rolling_speed(dq, est.base_angvel_radps, self.wheel_radius_m)
        grounded = np.asarray(planned, dtype=bool) & np.asarray(est.contact, dtype=bool)
        stalled = self._stall.update(dt_s, rolling, float(est.base_linvel_mps @ h), grounded,
                                     est.contact_force_n, h, n)
        self.stalls += int(stalled.any())
        self._stalled_legs |= stalled
        return bool(stalled.any())

    # --- the held reference (hold_own_reference) ------------------------------------------

    def held(self, own: WbcReference, plan: WbcReference, planned: np.ndarray, qp: np.ndarray,
             vp: np.ndarray, normal: np.ndarray, dt_s: float, mpc, t_s: float,  # noqa: ANN001
             felt: np.ndarray) -> WbcReference:
        """While the base stops for a step (hold_own_reference): the loop's own base
        reference (height and attitude over the estimated terrain, not the plan's: with
        the front wheels stopped at the riser the plan's base rises at up to 6.9 m/s^2 and
        lifts the robot off the ground), brought to a stop along the heading as in
        ``stopped_along_heading``, then rolled back off the riser and moved over the
        support of the legs that stay down; the ground legs' contact points held where
        they are, moving with the base; swing references from the plan; no planned
        contact forces. felt: (4,) bool, the wheels the estimator feels down.

        The steps, in order: :meth:`_brake` (the base's speed along the heading down to
        a standstill), :meth:`_roll_back` or :meth:`_over_support` (once stopped),
        :meth:`_held_contacts` (where the ground legs are held) and
        :meth:`_held_wheels` (their wheel references)."""
        n, R, h = _heading(qp, normal)
        a = self._brake(R, h, qp, vp, dt_s)
        shift_v = np.zeros(3)
        stopped = self._hold_v == 0.0
        if stopped and self._backed_m < self.params.stall_retreat_m:
            shift_v = self._roll_back(h, dt_s)
        elif stopped and self._hold_cp is not None:
            shift_v = self._over_support(mpc, t_s, h, dt_s)
        cp, cp_now = self._held_contacts(qp, n, planned, felt)
        zero = np.zeros((4, 3))
        cp_vel, cp_acc = _along(zero, h, self._hold_v), _along(zero, h, -a)
        wheel_pos, wheel_vel, wheel_acc = self._held_wheels(plan, qp, planned, cp - cp_now,
                                                            cp_vel, cp_acc)
        # The base waits where it stopped, at the height it had, not on the loop's own
        # plan: that runs on with the command (along a heading 10 deg off the base's it
        # pulls the reference 0.2 m sideways), and its height follows the plane, which
        # rises as a front wheel steps up.
        return dataclasses.replace(
            own, base_pos_W=self._hold_pos, base_linvel_W=self._hold_v * h + shift_v,
            base_linacc_W=-a * h, wheel_pos_W=wheel_pos, wheel_vel_W=wheel_vel,
            wheel_acc_W=wheel_acc, contact_pos_W=cp, contact_vel_W=cp_vel,
            contact_acc_W=cp_acc, contact_force_W=None)

    def _brake(self, R: np.ndarray, h: np.ndarray, qp: np.ndarray, vp: np.ndarray,
               dt_s: float) -> float:
        """The held base's speed along the heading h brought down by one tick of braking,
        its place advanced; the hold latched where the base is on its first tick. Returns
        the deceleration this tick [m/s^2] (0 once stopped)."""
        if self._hold_pos is None:
            self._hold_pos, self._hold_v = qp[:3].copy(), max(float((R @ np.asarray(vp[:3])) @ h), 0.0)
            # A hind wheel stopped by the riser (the front pair up already): the front
            # wheels carry the braking, harder (at 2 m/s^2 through CAN the base runs
            # 0.27 m on and a hind shank meets the edge); a front one: gentler (at 3 m/s^2
            # through CAN the hind wheels are unloaded, slip and the robot falls).
            self._brake_a = (self.params.brake_hind_mps2 if self._stalled_legs[2:].any()
                             else self.params.brake_mps2)
        a = self._brake_a if self._hold_v > 0.0 else 0.0
        self._hold_v = max(self._hold_v - self._brake_a * dt_s, 0.0)
        self._hold_pos = self._hold_pos + self._hold_v * dt_s * h
        return a

    def _roll_back(self, h: np.ndarray, dt_s: float) -> np.ndarray:
        """Stopped: first the whole robot rolls back stall_retreat_m off the riser, at
        shift_speed_mps (a hind wheel pressed against the riser, with the body pitched up
        by the front pair on the step, leans its shank over the edge into it). Returns
        the base's velocity this tick, W [m/s]."""
        p = self.params
        step = min(p.stall_retreat_m - self._backed_m, p.shift_speed_mps * dt_s)
        self._backed_m += step
        shift_v = -h * (step / dt_s)
        self._hold_pos = self._hold_pos + shift_v * dt_s
        return shift_v

    def _over_support(self, mpc, t_s: float, h: np.ndarray, dt_s: float) -> np.ndarray:  # noqa: ANN001
        """Stopped and rolled back: the base moves at shift_speed_mps over the support of
        the three legs that stay down while the plan's one lifting leg steps (held
        centred, the CoM lies outside the triangle of the other three when a front wheel
        lifts, and the robot tips towards it); the held contact points stay. Returns the
        base's velocity this tick, W [m/s]."""
        shift_v = np.zeros(3)
        leg = _next_step_leg(mpc, t_s)
        if leg != self._shift_leg:  # chosen once per step, from where the base stands
            self._shift_leg = leg
            self._shift_to = None if leg is None else self._support_target(leg, h)
        target = self._shift_to
        if target is not None:
            d = target - self._hold_pos[:2]
            dist = float(np.linalg.norm(d))
            if dist > 1e-4:
                step = min(dist, self.params.shift_speed_mps * dt_s)
                shift_v[:2] = d / dist * (step / dt_s)
                self._hold_pos = self._hold_pos + shift_v * dt_s
                self._hold_from = self._hold_from + shift_v * dt_s  # feet stay
        return shift_v

    def _support_target(self, leg: int, h: np.ndarray) -> np.ndarray:
        """(2,) where the base waits while ``leg`` steps, W [m]: support_margin_m inside
        the triangle of the other three held contact points, nearest to where the base
        stands with the stepping leg at its nominal place along the heading (a hind wheel
        at the riser with the base 0.12 m ahead of that leans its shank over the edge)."""
        held_cp = self._hold_cp + (self._hold_pos - self._hold_from)
        lead = (held_cp[leg] - self._hold_pos) @ h - self.geometry.contact_offsets_P[leg, 0]
        start = (self._hold_pos + lead * h)[:2]
        return _support_centre(leg, held_cp, start, self.params.support_margin_m)

    def _held_contacts(self, qp: np.ndarray, n: np.ndarray, planned: np.ndarray,
                       felt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(held contact points, actual contact points), each (4, 3), W [m].

        Each ground leg's contact point is held where it was when the hold began (or
        where the leg came down), moving with the base's hold place (a reference that
        follows the legs lets the hind wheels roll 0.35 m under the body). A leg in the
        air, or planned down again but not yet felt since it lifted, is still coming
        down: its held place follows it (held where the plan's touch-down found it, a
        stepped wheel can stand unloaded above the step, never felt, while the robot
        lifts the next leg onto it)."""
        cp_now = self.tracker.contact_points(qp, n)
        if self._hold_cp is None:
            self._hold_cp, self._hold_from = cp_now.copy(), self._hold_pos.copy()
        air = ~np.asarray(planned, dtype=bool)
        self._landed = (self._landed | felt) & ~air
        air = air | ~self._landed
        self._hold_cp[air] = cp_now[air] - (self._hold_pos - self._hold_from)
        return self._hold_cp + (self._hold_pos - self._hold_from), cp_now

    def _held_wheels(self, plan: WbcReference, qp: np.ndarray, planned: np.ndarray,
                     cp_off: np.ndarray, cp_vel: np.ndarray,
                     cp_acc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Wheel-centre references (position, velocity, acceleration), each (4, 3), W: a
        ground leg's is its own wheel moved by its contact point's offset cp_off from its
        held place (it moves as its held contact point does), a swing leg's the plan's.

        A ground leg that bounces off (felt in the air for a moment, see the loop's
        ``_with_reach``) is a swing leg to the WBC and tracks its wheel reference: its
        held place, not the plan's. The plan's wheel of a leg just landed on the step
        lies at the riser under the one terrain plane, and tracking it pulls the wheel
        back off the edge."""
        g = np.asarray(planned, dtype=bool)
        wheel_pos, wheel_vel = plan.wheel_pos_W.copy(), plan.wheel_vel_W.copy()
        wheel_acc = plan.wheel_acc_W.copy()
        wheel_pos[g] = self.tracker.wheel_centres(qp)[g] + cp_off[g]
        wheel_vel[g], wheel_acc[g] = cp_vel[g], cp_acc[g]
        self.held_ground = g.copy()
        return wheel_pos, wheel_vel, wheel_acc

    # --- the plan's reference stopped (hold_own_reference off), stumbles, stepping swings --

    def stopped_along_heading(self, ref: WbcReference, qp: np.ndarray, vp: np.ndarray,
                              normal: np.ndarray, dt_s: float) -> WbcReference:
        """The plan brought to a stop along the heading (in the terrain plane): from where
        the base is when the legs begin to step, at its speed then, braking at
        ``brake_mps2`` to a standstill that is then held (a reference that follows the
        base lets the legs pressed against the riser push it back; one latched where the
        base was when it still drove at 1 m/s asks the WBC for an infeasible brake): base,
        wheel and contact references translated by the plan's lead over that stop, with
        no velocity or acceleration along the heading (else the ground legs roll on with
        the plan while the base stands); across the heading and along the normal the plan
        is kept."""
        n, R, h = _heading(qp, normal)
        if self._hold_pos is None:
            R_v = R @ np.asarray(vp[:3])
            self._hold_pos, self._hold_v = qp[:3].copy(), max(float(R_v @ h), 0.0)
        a = self.params.brake_mps2 if self._hold_v > 0.0 else 0.0
        self._hold_v = max(self._hold_v - self.params.brake_mps2 * dt_s, 0.0)
        self._hold_pos = self._hold_pos + self._hold_v * dt_s * h
        shift = ((self._hold_pos - ref.base_pos_W) @ h) * h

        v, dv = self._hold_v, -a
        return dataclasses.replace(
            ref, base_pos_W=ref.base_pos_W + shift, base_linvel_W=_along(ref.base_linvel_W, h, v),
            base_linacc_W=_along(ref.base_linacc_W, h, dv), wheel_pos_W=ref.wheel_pos_W + shift,
            wheel_vel_W=_along(ref.wheel_vel_W, h, v), wheel_acc_W=_along(ref.wheel_acc_W, h, dv),
            contact_pos_W=ref.contact_pos_W + shift, contact_vel_W=_along(ref.contact_vel_W, h, v),
            contact_acc_W=_along(ref.contact_acc_W, h, dv))

    def with_stumble(self, ref: WbcReference, stumbling: np.ndarray, qp: np.ndarray,
                     normal: np.ndarray) -> WbcReference:
        """Swinging wheels felt in contact: their reference along the heading (in the
        terrain plane) is set ``stumble_retreat_m`` behind the wheel's actual place, with
        no velocity along it; lateral and normal references are kept."""
        if not stumbling.any():
            return ref
        _, _, h = _heading(qp, normal)
        actual = self.tracker.wheel_centres(qp)
        pos, vel, acc = ref.wheel_pos_W.copy(), ref.wheel_vel_W.copy(), ref.wheel_acc_W.copy()
        for i in np.flatnonzero(stumbling):
            pos[i] += ((actual[i] - pos[i]) @ h - self.params.stumble_retreat_m) * h
            vel[i] -= (vel[i] @ h) * h
            acc[i] -= (acc[i] @ h) * h
        return dataclasses.replace(ref, wheel_pos_W=pos, wheel_vel_W=vel, wheel_acc_W=acc)

    def with_step_swing(self, ref: WbcReference, mpc, t_s: float, planned: np.ndarray,  # noqa: ANN001
                        felt: np.ndarray, qp: np.ndarray, normal: np.ndarray) -> WbcReference:
        """Stepping swings (the plan carries a swing apex: a wheel was held back by a
        step): rise first, move on only once the wheel is up.

        Along the normal the wheel centre is asked for at least ``apex`` over where it
        lifted off, reached 35 % into the swing; along the heading it stays
        ``stumble_retreat_m`` behind its lift-off place until it has risen by 70 % of the
        apex, and moves on to the plan's reference (at least ``step_over_m`` beyond its
        lift-off place) as it rises from 70 to 95 % of it; sideways it stays where it
        lifted off (the MPC's plan raises the wheel by swinging the leg out sideways,
        0.3 m with HAA at 24 deg, and the wheel rises only 0.16 m). Once over the edge
        (at that place and risen by 70 %, or 95 % into the swing) it comes down as the
        plan says; a wheel felt in contact then (it came down on the step) is held where
        it is."""
        lifting = ~planned & self._was_planned
        self._was_planned = planned.copy()
        apex = getattr(mpc, "swing_apex_m", None)
        actual = self.tracker.wheel_centres(qp) if (lifting.any() or apex is not None) else None
        for i in np.flatnonzero(lifting):
            self._lift_t[i], self._lift_p[i], self._advanced[i] = t_s, actual[i], False
        if apex is None:
            return ref
        n, _, h = _heading(qp, normal)
        pos, vel, acc = ref.wheel_pos_W.copy(), ref.wheel_vel_W.copy(), ref.wheel_acc_W.copy()
        k = np.arange(mpc.contact.shape[0])
        lat = np.cross(n, h)
        for i in np.flatnonzero(~planned & np.isfinite(self._lift_t)):
            later = (mpc.t0_s + k * mpc.dt_s > t_s) & mpc.contact[:, i]
            t_td = mpc.t0_s + k[later][0] * mpc.dt_s if later.any() else t_s + mpc.dt_s
            dur = max(t_td - self._lift_t[i], 0.2)
            s = min(max((t_s - self._lift_t[i]) / dur, 0.0), 1.0)
            a = float(apex[i])
            p0 = self._lift_p[i]
            up = (actual[i] - p0) @ n
            x_hold = p0 @ h - self.params.stumble_retreat_m
            x_plan = max(pos[i] @ h, p0 @ h + self.params.step_over_m)
            self._advanced[i] |= bool(actual[i] @ h >= x_plan - 0.03 and up >= 0.7 * a) or s > 0.95
            if self._advanced[i] and felt[i]:  # down (early, on the step): stay there
                pos[i] = actual[i] - 0.01 * n
                vel[i] = 0.0
                acc[i] = 0.0
                continue
            if self._advanced[i]:  # over the edge: come down as the plan says
                continue
            advance = _smooth((up / max(a, 1e-6) - 0.7) / 0.25)
            z = max(pos[i] @ n, p0 @ n + a * _smooth(s / 0.35))
            x = x_hold + advance * (x_plan - x_hold)
            pos[i] += (z - pos[i] @ n) * n + (x - pos[i] @ h) * h + (p0 - pos[i]) @ lat * lat
            vel[i] -= (vel[i] @ n) * n + (1.0 - advance) * (vel[i] @ h) * h + (vel[i] @ lat) * lat
            acc[i] -= (acc[i] @ n) * n + (acc[i] @ h) * h + (acc[i] @ lat) * lat
        return dataclasses.replace(ref, wheel_pos_W=pos, wheel_vel_W=vel, wheel_acc_W=acc)


def _heading(qp: np.ndarray, normal: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The unit normal, the base's rotation W and its heading in the terrain plane (unit)."""
    n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    R = rot_from_wxyz(np.array([qp[6], qp[3], qp[4], qp[5]]))
    h = R[:, 0] - (R[:, 0] @ n) * n
    h /= np.linalg.norm(h)
    return n, R, h


def _along(v: np.ndarray, h: np.ndarray, x: float) -> np.ndarray:
    """Vectors v (3,) or (k, 3) with their component along the unit heading h replaced by x."""
    return (v - (v @ h)[..., None] * h if v.ndim > 1 else v - (v @ h) * h) + x * h


def _next_step_leg(mpc, t_s: float) -> int | None:  # noqa: ANN001 - planner.mpc.MpcPlan
    """The one leg an MPC plan lifts from t_s on, in its horizon (None: none or several)."""
    c = np.asarray(mpc.contact, dtype=bool)
    times = mpc.t0_s + mpc.dt_s * np.arange(c.shape[0])
    ahead = times >= t_s - mpc.dt_s
    lifting = [i for i in range(4) if (~c[ahead, i]).any()]
    return lifting[0] if len(lifting) == 1 else None


def _support_centre(leg: int, contact_W: np.ndarray, base_xy: np.ndarray,
                    margin_m: float) -> np.ndarray:
    """(2,) where the base should stand [m] while ``leg`` steps: the point nearest to
    ``base_xy`` (2,) [m] that lies ``margin_m`` inside the triangle of the three legs
    that stay down (or 0.8 of the inradius, if the triangle is smaller). contact_W:
    (4, 3) contact points, W."""
    tri = [np.asarray(contact_W)[j, :2] for j in range(4) if j != leg]
    a, b, d = tri
    la, lb, ld = np.linalg.norm(b - d), np.linalg.norm(a - d), np.linalg.norm(a - b)
    inc = (la * a + lb * b + ld * d) / (la + lb + ld)

    def inside(p: np.ndarray) -> float:  # distance to the nearest edge, < 0 outside
        out = np.inf
        for u, w in ((a, b), (b, d), (d, a)):
            e = w - u
            nrm = np.array([-e[1], e[0]]) / np.linalg.norm(e)
            if nrm @ (inc - u) < 0.0:
                nrm = -nrm
            out = min(out, float(nrm @ (p - u)))
        return out

    want = min(margin_m, 0.8 * inside(inc))
    base_xy = np.asarray(base_xy, dtype=float)
    if inside(base_xy) >= want:
        return base_xy
    # The nearest point of the triangle shrunk by ``want``: on one of its edges or at one
    # of its corners (each the start projected onto an edge's inward-shifted line).
    best, best_d = inc, float(np.linalg.norm(inc - base_xy))
    for u, w in ((a, b), (b, d), (d, a)):
        e = w - u
        nrm = np.array([-e[1], e[0]]) / np.linalg.norm(e)
        if nrm @ (inc - u) < 0.0:
            nrm = -nrm
        u2 = u + want * nrm
        t = float((base_xy - u2) @ e / (e @ e))
        for q in (u2 + min(max(t, 0.0), 1.0) * e, u2 + t * e):
            if inside(q) >= want - 1e-9 and np.linalg.norm(q - base_xy) < best_d:
                best, best_d = q, float(np.linalg.norm(q - base_xy))
    for lam in np.linspace(0.0, 1.0, 41):  # the corners of the shrunk triangle, roughly
        q = inc + lam * (np.array([a, b, d]) - inc)
        for qq in q:
            if inside(qq) >= want - 1e-9 and np.linalg.norm(qq - base_xy) < best_d:
                best, best_d = qq, float(np.linalg.norm(qq - base_xy))
    return best


def _smooth(x: float) -> float:
    """Smoothstep of x clipped to [0, 1]: 0 -> 0, 1 -> 1, zero slope at both ends."""
    x = min(max(float(x), 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)

