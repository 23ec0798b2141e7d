"""Worst-case CAN frame lengths and bus load; the classical-vs-FD decision.

Frame length (worst-case bit stuffing)
--------------------------------------
Classical CAN, 11-bit identifier, ``s`` data bytes (Davis, Burns, Bril, Lukkien,
"Controller Area Network (CAN) schedulability analysis: refuted, revisited and
revised", Real-Time Systems 35, 2007, eq. (1) with g = 34)::

    bits(s) = 47 + 8 s + floor((34 + 8 s - 1) / 4)

47 = the 44 fixed frame bits (SOF, id, RTR, IDE, r0, DLC, CRC 15, CRC del, ACK,
ACK del, EOF 7) + 3 bits interframe space; the 34 + 8 s bits from SOF to the end
of the CRC are stuffed, worst case one stuff bit per 4 bits after the first 5.
s = 8 gives 135 bits.

CAN FD (ISO 11898-1:2015), 11-bit identifier, bit-rate switch on, ``n`` data
bytes (n in 0..8, 12, 16, 20, 24, 32, 48, 64):

* nominal (arbitration) rate: SOF, id 11, RRS, IDE, FDF, res, BRS = 17 bits, at
  most 4 dynamic stuff bits in them, plus CRC delimiter, ACK, ACK delimiter,
  EOF 7, IFS 3 = 13 bits; 34 bits in all;
* data rate: ESI + DLC = 5 bits, 8 n data bits, the remaining dynamic stuff bits
  floor((17 + 5 + 8 n - 1) / 4) - 4 (the total over SOF..end of data is bounded
  by floor((L - 1) / 4); placing 4 of them in the slow phase is the worst case),
  then the stuff count (4 bits) + CRC (17 bits for n <= 16, 21 bits above) with
  their fixed stuff bits (one before the stuff count and one every 4 bits:
  6 for CRC-17, 7 for CRC-21), i.e. 27 or 32 bits.

Without BRS the whole frame runs at the nominal rate.

Decision: CAN FD, 1 Mbit/s nominal / 5 Mbit/s data
--------------------------------------------------
One bus (one leg) at 400 Hz: SYNC + 4 drives x (command + state) per tick, plus
4 heartbeats at 10 Hz (numbers from :func:`compare_designs`, asserted in the
tests; ERROR frames are events and not counted)::

    classical 1 Mbit/s, split frames (CMD_A 8 B + CMD_B 8 B, STATE_A 8 B
    + STATE_B 4 B, SYNC 5 B, HEARTBEAT 2 B):           84.5 % of the bus
    CAN FD 1/5 Mbit/s (COMMAND 16 B, STATE 12 B,
    SYNC 5 B, HEARTBEAT 2 B, all with BRS):             24.2 % of the bus

    CAN FD 1/5 Mbit/s, per leg (COMMAND_FD 64 B with the
    tick instead of SYNC, STATE_FD 48 B, HEARTBEAT 2 B): 12.5 % of the bus

The classical split design is above the 80 % ceiling (and above the ~70 % where
CAN's worst-case latency for the lowest-priority frames grows quickly); it would
have to drop the per-tick gains or state flags. CAN FD carries one complete
joint-PD command and one complete state per drive and tick, so a drive never
applies half a setpoint from two different ticks (no CMD_A/CMD_B pairing), and
leaves room for 400 Hz -> 1 kHz (60 %). The cost: FD-capable transceivers and
the ``fd=True`` bus flag everywhere (python-can's virtual and udp_multicast
interfaces both carry FD frames).

Per leg (the default frame layout): the bus load halves again, but the reason is CPU,
not the bus: in the emulation every frame costs each side a send or receive syscall,
a log line and a decode, and 36 frames per tick on the four buses were ~1.4 ms of the
~6.6 ms CPU a lockstep tick cost (plant, drives, locomotion loop), on the critical path
of a 2-core machine. One COMMAND_FD and one STATE_FD per bus (8 frames per tick) cut
that to ~0.9 ms (``README.md``: "CAN").
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from rwlink.errors import ConfigError

#: Valid CAN FD payload lengths in bytes.
FD_LENGTHS: tuple[int, ...] = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)

NOMINAL_BITRATE = 1_000_000  # bit/s
DATA_BITRATE = 5_000_000  # bit/s, CAN FD data phase


def classical_frame_bits(dlc: int) -> int:
    """Worst-case length in bits of a classical 11-bit-id data frame, incl. 3 bits IFS."""
    if not 0 <= dlc <= 8:
        raise ConfigError(f"classical CAN DLC must be 0..8, got {dlc}")
    return 47 + 8 * dlc + (34 + 8 * dlc - 1) // 4


@dataclass(frozen=True)
class FdFrameBits:
    """Worst-case bit counts of one CAN FD frame, split by the rate they run at."""

    nominal: int  # bits at the arbitration rate
    data: int  # bits at the data rate (at the nominal rate too if BRS is off)

    def duration_s(self, nominal_bitrate: float, data_bitrate: float) -> float:
        """Frame time in s."""
        return self.nominal / nominal_bitrate + self.data / data_bitrate


def fd_frame_bits(n_bytes: int) -> FdFrameBits:
    """Worst-case bits of a CAN FD 11-bit-id frame with ``n_bytes`` payload (see module doc)."""
    if n_bytes not in FD_LENGTHS:
        raise ConfigError(f"CAN FD payload must be one of {FD_LENGTHS}, got {n_bytes}")
    crc_field = 27 if n_bytes <= 16 else 32
    dynamic_stuff = (17 + 5 + 8 * n_bytes - 1) // 4
    return FdFrameBits(nominal=17 + 4 + 13, data=5 + 8 * n_bytes + (dynamic_stuff - 4) + crc_field)


def frame_time_s(
    n_bytes: int,
    *,
    fd: bool,
    nominal_bitrate: float = NOMINAL_BITRATE,
    data_bitrate: float = DATA_BITRATE,
    brs: bool = True,
) -> float:
    """Worst-case time in s one frame occupies the bus."""
    if not fd:
        return classical_frame_bits(n_bytes) / nominal_bitrate
    bits = fd_frame_bits(n_bytes)
    return bits.duration_s(nominal_bitrate, data_bitrate if brs else nominal_bitrate)


def bus_load_pct(
    frames_per_s: Mapping[int, float],
    bitrate: float = NOMINAL_BITRATE,
    *,
    fd: bool = False,
    data_bitrate: float = DATA_BITRATE,
) -> float:
    """Worst-case bus load in % for a frame mix ``{payload bytes (DLC): frames per s}``.

    ``bitrate`` is the (nominal) bit rate in bit/s; ``data_bitrate`` the CAN FD data
    phase rate in bit/s (ignored for classical CAN).
    """
    busy = sum(
        rate * frame_time_s(n, fd=fd, nominal_bitrate=bitrate, data_bitrate=data_bitrate)
        for n, rate in frames_per_s.items()
    )
    return 100.0 * busy


@dataclass(frozen=True)
class DesignLoad:
    """Bus load of one frame design on one bus."""

    name: str
    fd: bool
    frames_per_s: Mapping[int, float]  # payload bytes -> frames/s
    load_pct: float


def frame_mix(
    sync_bytes: int,
    command_bytes: tuple[int, ...],
    state_bytes: tuple[int, ...],
    heartbeat_bytes: int,
    *,
    rate_hz: float,
    heartbeat_hz: float,
    drives: int = 4,
) -> dict[int, float]:
    """Frames/s by payload size for SYNC + drives x (commands + states) per tick + heartbeats."""
    mix: dict[int, float] = {}

    def add(n: int, rate: float) -> None:
        mix[n] = mix.get(n, 0.0) + rate

    add(sync_bytes, rate_hz)
    for n in (*command_bytes, *state_bytes):
        add(n, drives * rate_hz)
    add(heartbeat_bytes, drives * heartbeat_hz)
    return mix


#: The rejected classical alternative: CMD_A (counter, mode, control, q_ref, dq_ref: 8 B),
#: CMD_B (counter, tau_ff, kp, kd: 8 B), STATE_A (counter, state, mode, q, dq, flags: 8 B),
#: STATE_B (counter, tau, temperature: 4 B).
CLASSICAL_SPLIT = {"command": (8, 8), "state": (8, 4)}


def per_leg_design(
    fd_sizes: Mapping[str, int],
    *,
    rate_hz: float = 400.0,
    heartbeat_hz: float = 10.0,
    nominal_bitrate: float = NOMINAL_BITRATE,
    data_bitrate: float = DATA_BITRATE,
) -> DesignLoad:
    """Load of one bus with the per-leg frames: COMMAND_FD + STATE_FD per tick (no SYNC),
    4 heartbeats at ``heartbeat_hz``; sizes as for :func:`compare_designs`."""
    mix: dict[int, float] = {}
    for n, rate in ((fd_sizes["command_fd"], rate_hz), (fd_sizes["state_fd"], rate_hz),
                    (fd_sizes["heartbeat"], 4 * heartbeat_hz)):
        mix[n] = mix.get(n, 0.0) + rate
    return DesignLoad("CAN FD per leg", True, mix,
                      bus_load_pct(mix, nominal_bitrate, fd=True, data_bitrate=data_bitrate))


def compare_designs(
    fd_sizes: Mapping[str, int],
    *,
    rate_hz: float = 400.0,
    heartbeat_hz: float = 10.0,
    nominal_bitrate: float = NOMINAL_BITRATE,
    data_bitrate: float = DATA_BITRATE,
) -> tuple[DesignLoad, DesignLoad]:
    """(classical split, CAN FD) load of one bus.

    ``fd_sizes`` maps ``"sync"``, ``"command"``, ``"state"``, ``"heartbeat"`` to payload
    bytes, normally read from the DBC (:meth:`CanCodec.payload_sizes`).
    """
    classical = frame_mix(
        fd_sizes["sync"], CLASSICAL_SPLIT["command"], CLASSICAL_SPLIT["state"], fd_sizes["heartbeat"],
        rate_hz=rate_hz, heartbeat_hz=heartbeat_hz,
    )
    fd = frame_mix(
        fd_sizes["sync"], (fd_sizes["command"],), (fd_sizes["state"],), fd_sizes["heartbeat"],
        rate_hz=rate_hz, heartbeat_hz=heartbeat_hz,
    )
    return (
        DesignLoad("classical split", False, classical, bus_load_pct(classical, nominal_bitrate)),
        DesignLoad(
            "CAN FD", True, fd, bus_load_pct(fd, nominal_bitrate, fd=True, data_bitrate=data_bitrate)
        ),
    )
