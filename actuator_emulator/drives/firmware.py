"""Drive firmware: CiA 402-like state machine, command watchdog, faults, thermal model.

Vectorized over the ``n`` drives of a bank: every array here is (n,). Time is sim time
passed in by the caller (no wall clock). The firmware never raises on a bad control
word: it refuses it and reports it in the returned mask.

States and control words::

    DISABLED --ENABLE--> READY --OPERATE--> OPERATIONAL
    READY/OPERATIONAL --SHUTDOWN--> DISABLED      OPERATIONAL --ENABLE--> READY
    any --(error)--> FAULT --FAULT_RESET--> DISABLED  (refused while a cause persists)

A word that names the current state's own transition target (e.g. OPERATE while
OPERATIONAL) is an accepted no-op. What the drive applies: DISABLED -> zero current
(limp joint); READY -> FREEZE at the position on entry; OPERATIONAL -> the commanded
mode; FAULT -> the configured safe reaction (FREEZE or DAMPING).

Position limits (design choice): a drive outside the caller's [q_min, q_max] and moving
further out latches POSITION_LIMIT (-> FAULT, safe reaction). A joint at rest or moving
back in does not re-trigger, so after FAULT_RESET it can be commanded back inside.
"""

from __future__ import annotations

from enum import IntEnum, IntFlag

import numpy as np

from actuator_emulator.drives.params import FirmwareParams, SafeReaction, ThermalParams


class DriveState(IntEnum):
    DISABLED = 0
    READY = 1
    OPERATIONAL = 2
    FAULT = 3


class ControlWord(IntEnum):
    NONE = 0
    SHUTDOWN = 1
    ENABLE = 2
    OPERATE = 3
    FAULT_RESET = 4


class Mode(IntEnum):
    """Joint-level command modes (what OPERATIONAL applies)."""

    FREEZE = 0
    TORQUE = 1
    JOINT_PD = 2
    VELOCITY = 3   # wheel drives only
    DISABLE = 4


class ErrorCode(IntFlag):
    NONE = 0
    OVER_CURRENT = 1
    OVER_TEMPERATURE = 2
    POSITION_LIMIT = 4
    COMMAND_TIMEOUT = 8
    BUS_ERROR = 16


_S = DriveState
_W = ControlWord
# (state, word) -> next state; everything else (except NONE) is refused.
_TRANSITIONS: dict[tuple[int, int], int] = {
    (_S.DISABLED, _W.ENABLE): _S.READY,
    (_S.DISABLED, _W.SHUTDOWN): _S.DISABLED,
    (_S.READY, _W.OPERATE): _S.OPERATIONAL,
    (_S.READY, _W.SHUTDOWN): _S.DISABLED,
    (_S.READY, _W.ENABLE): _S.READY,
    (_S.OPERATIONAL, _W.SHUTDOWN): _S.DISABLED,
    (_S.OPERATIONAL, _W.ENABLE): _S.READY,
    (_S.OPERATIONAL, _W.OPERATE): _S.OPERATIONAL,
}
_NEXT = np.full((4, 5), -1, dtype=np.int8)
for (_s, _w), _t in _TRANSITIONS.items():
    _NEXT[_s, _w] = _t
_NEXT[:, _W.NONE] = np.arange(4)
_NEXT_L: list[list[int]] = _NEXT.tolist()

# Plain-int constants for the list-based per-tick code (IntEnum compares are slower).
_DISABLED, _READY, _OPERATIONAL, _FAULT = 0, 1, 2, 3
_FAULT_RESET = int(_W.FAULT_RESET)
_M_FREEZE, _M_DISABLE = int(Mode.FREEZE), int(Mode.DISABLE)


def as_list(x, n: int, dtype=float) -> list:
    """``x`` broadcast to (n,) as a Python list (dtype None: keep x's dtype)."""
    a = np.asarray(x, dtype)
    if a.shape != (n,):
        a = np.broadcast_to(a, (n,))
    return a.tolist()


class _Lists:
    """The firmware state of one tick as Python lists (scalar math beats numpy calls on
    the few drives of a bank); loaded from and stored back to the Firmware's arrays."""

    __slots__ = ("state", "errors", "temp", "sat_t", "last", "fault_t")


class Firmware:
    """State machine, watchdog and fault supervision of ``n`` drives.

    Args:
        n: number of drives.
        params: firmware parameters.
        thermal: winding thermal model.
        q_min_rad, q_max_rad: (n,) joint position limits (None: no limit).
        t0_s: sim time at construction (watchdog starts here).

    The state lives in the (n,) arrays below. The per-tick work runs on Python lists
    (``_load`` ... ``_store``; the ``_*_l`` methods); the public methods wrap them.
    """

    def __init__(self, n: int, params: FirmwareParams, thermal: ThermalParams,
                 q_min_rad: np.ndarray | None = None, q_max_rad: np.ndarray | None = None,
                 t0_s: float = 0.0) -> None:
        self.n = n
        self.params = params
        self.thermal = thermal
        self.q_min = np.full(n, -np.inf) if q_min_rad is None else np.asarray(q_min_rad, float)
        self.q_max = np.full(n, np.inf) if q_max_rad is None else np.asarray(q_max_rad, float)
        self.state = np.full(n, DriveState.DISABLED, dtype=np.int8)
        self.errors = np.zeros(n, dtype=np.int64)
        self.temperature_c = np.full(n, thermal.ambient_c)
        self.saturated_time_s = np.zeros(n)
        self.last_command_s = np.full(n, t0_s)
        #: Sim time at which each drive last entered FAULT (nan: never).
        self.fault_time_s = np.full(n, np.nan)
        self._decay_key: tuple | None = None
        self._decay = 1.0

    # -- list views of the state (one load/store per tick) ----------------------------
    def _load(self) -> _Lists:
        s = _Lists()
        s.state = self.state.tolist()
        s.errors = self.errors.tolist()
        s.temp = self.temperature_c.tolist()
        s.sat_t = self.saturated_time_s.tolist()
        s.last = self.last_command_s.tolist()
        s.fault_t = self.fault_time_s.tolist()
        return s

    def _store(self, s: _Lists) -> None:
        self.state = np.array(s.state, dtype=np.int8)
        self.errors = np.array(s.errors, dtype=np.int64)
        self.temperature_c = np.array(s.temp, dtype=float)
        self.saturated_time_s = np.array(s.sat_t, dtype=float)
        self.last_command_s = np.array(s.last, dtype=float)
        self.fault_time_s = np.array(s.fault_t, dtype=float)

    # -- control words ------------------------------------------------------------
    def control(self, words: np.ndarray) -> np.ndarray:
        """Apply control words (n,) int; returns (n,) bool: True where refused."""
        s = self._load()
        refused = self._control_l(s, as_list(words, self.n, np.int64))
        self._store(s)
        return np.array(refused, dtype=bool)

    def _control_l(self, s: _Lists, words: list[int]) -> list[bool]:
        st, refused = s.state, []
        reset_t = self.thermal.reset_temperature_c
        for i, w in enumerate(words):
            bad = w < 0 or w > 4
            if bad:
                w = 0
            cur = st[i]
            nxt = _NEXT_L[cur][w]
            # FAULT_RESET is refused while the cause persists: winding still hot.
            if cur == _FAULT and w == _FAULT_RESET and not s.temp[i] > reset_t:
                nxt = _DISABLED
                s.errors[i] = 0
                s.sat_t[i] = 0.0
            refused.append(bad or nxt < 0)
            if nxt >= 0:
                st[i] = nxt
        return refused

    # -- supervision ----------------------------------------------------------------
    def _fault(self, mask: np.ndarray, code: ErrorCode, t_s: float) -> None:
        s = self._load()
        self._fault_l(s, as_list(mask, self.n, bool), int(code), t_s)
        self._store(s)

    @staticmethod
    def _fault_l(s: _Lists, mask: list[bool], code: int, t_s: float) -> None:
        st = s.state
        for i, m in enumerate(mask):
            if m:
                if st[i] != _FAULT:
                    s.fault_t[i] = t_s
                s.errors[i] |= code
                st[i] = _FAULT

    def supervise(self, t_s: float, command_valid: np.ndarray, q: np.ndarray, dq: np.ndarray,
                  bus_error: np.ndarray | None = None) -> None:
        """Per-tick checks at sim time t_s: watchdog, position limits, bus errors."""
        n = self.n
        s = self._load()
        self._supervise_l(s, t_s, as_list(command_valid, n, bool), as_list(q, n),
                          as_list(dq, n), None if bus_error is None else as_list(bus_error, n, bool))
        self._store(s)

    def _supervise_l(self, s: _Lists, t_s: float, valid: list[bool], q: list[float],
                     dq: list[float], bus_error: list[bool] | None) -> None:
        st, last = s.state, s.last
        tmo = self.params.command_timeout_s
        qmin, qmax = self.q_min.tolist(), self.q_max.tolist()
        timeout, limit = [], []
        for i in range(self.n):
            if valid[i]:
                last[i] = t_s
            active = st[i] != _DISABLED
            # A watchdog only matters while the drive is energised and expects commands.
            timeout.append(active and st[i] != _FAULT and t_s - last[i] > tmo)
            qi, dqi = q[i], dq[i]
            limit.append(active and ((qi > qmax[i] and dqi > 0) or (qi < qmin[i] and dqi < 0)))
        if any(timeout):
            self._fault_l(s, timeout, int(ErrorCode.COMMAND_TIMEOUT), t_s)
        if any(limit):
            self._fault_l(s, limit, int(ErrorCode.POSITION_LIMIT), t_s)
        if bus_error is not None:
            self._fault_l(s, bus_error, int(ErrorCode.BUS_ERROR), t_s)

    def account(self, t_s: float, dt_s: float, current_sq_mean_a2: np.ndarray,
                saturated_fraction: np.ndarray) -> None:
        """After a tick of length dt_s: thermal model (exact first-order step), over-current."""
        s = self._load()
        self._account_l(s, t_s, dt_s, as_list(current_sq_mean_a2, self.n),
                        as_list(saturated_fraction, self.n))
        self._store(s)

    def _account_l(self, s: _Lists, t_s: float, dt_s: float, i2: list[float],
                   sat: list[float]) -> None:
        th = self.thermal
        key = (dt_s, th)
        if self._decay_key != key:
            tau = th.thermal_resistance_k_per_w * th.thermal_capacitance_j_per_k
            self._decay = float(np.exp(-dt_s / tau))
            self._decay_key = key
        f = self._decay
        amb, lim = th.ambient_c, th.temperature_limit_c
        rr = th.thermal_resistance_k_per_w * th.winding_resistance_ohm
        oc = self.params.over_current_time_s
        temp, sat_t = s.temp, s.sat_t
        hot, over = [], []
        for i in range(self.n):
            t_inf = amb + rr * i2[i]
            temp[i] = ti = t_inf + (temp[i] - t_inf) * f
            hot.append(ti > lim)
            # "Sustained": saturated for most of each tick, reset by one unsaturated tick.
            sat_t[i] = st = sat_t[i] + dt_s if sat[i] >= 0.5 else 0.0
            over.append(st > oc)
        if any(hot):
            self._fault_l(s, hot, int(ErrorCode.OVER_TEMPERATURE), t_s)
        if any(over):
            self._fault_l(s, over, int(ErrorCode.OVER_CURRENT), t_s)

    # -- what to apply ----------------------------------------------------------------
    def reaction(self, mode: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Resolve state x commanded mode into (freeze, damping, limp) masks (n,) bool;
        where none is set the commanded mode applies."""
        freeze, damping, limp = self._reaction_l(self.state.tolist(),
                                                 as_list(mode, self.n, None))
        return (np.array(freeze, dtype=bool), np.array(damping, dtype=bool),
                np.array(limp, dtype=bool))

    def _reaction_l(self, state: list[int], mode: list[int]):
        fr = self.params.safe_reaction is SafeReaction.FREEZE
        freeze, damping, limp = [], [], []
        for st, m in zip(state, mode, strict=True):
            op = st == _OPERATIONAL
            fault = st == _FAULT
            freeze.append(st == _READY or (op and m == _M_FREEZE) or (fault and fr))
            damping.append(fault and not fr)
            limp.append(st == _DISABLED or (op and m == _M_DISABLE))
        return freeze, damping, limp
