"""Open the four drive buses by name, isolated per run.

Channel scheme (a pure function of (run id, bus), so every process of a run
agrees without talking):

* ``virtual``: channel ``"rollerwalk/<run id>/<bus>"`` (in-process only).
* ``udp_multicast``: h = SHA-256("<run id>/<bus>");
  group ``ff11::<last 64 bits of h>`` -- ``ff11`` = transient, *interface-local*
  scope: Linux delivers such datagrams only through the host's multicast loopback and
  never puts them on a wire, and the hop limit is set to 0 on top;
  port ``20000 + 4 * (H(run id) mod 3000) + bus index`` (20000..31999, below Linux's
  ephemeral range 32768..60999): the 4 buses of one run get 4 distinct ports.
* ``socketcan``: the channel is used as given (``can0`` ...).

udp_multicast caveats found in python-can 4.6 (``can/interfaces/udp_multicast/bus.py``):

1. The socket binds ``("", port)`` (wildcard) and Linux's ``IPV6_MULTICAST_ALL``
   defaults to 1, so a socket receives *every* group joined by *any* socket on the
   same port -- distinct groups alone do not isolate runs (measured here). Hence a
   distinct port per (run, bus), and :func:`open_bus` also sets
   ``IPV6_MULTICAST_ALL = 0`` on the socket (through a private attribute, best-effort).
   Two runs whose run-id hashes land on the same port block (p = 1/3000) are still
   separated by the group as long as that option took.
2. ``receive_own_messages=True`` is refused, and with the (required) multicast loop a
   bus *does* receive its own frames. :func:`open_bus` stamps every sent frame's
   ``channel`` (which python-can packs into the datagram) with a per-bus-object token
   and drops received frames carrying it; received frames get the group as channel.
3. No delivery or ordering guarantee (UDP), no arbitration; timestamps of received
   frames are the kernel's receive time (wall clock), not sim time.
"""

from __future__ import annotations

import copy
import hashlib
import ipaddress
import logging
import secrets
import socket
import struct
import time
from collections.abc import Collection, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Literal

import can
from can.interfaces.udp_multicast import UdpMulticastBus

from rwlink.errors import ConfigError

try:
    import msgpack  # python-can's udp_multicast wire format
except ImportError:  # pragma: no cover - python-can needs it for udp_multicast
    msgpack = None

from .codec import BUS_NAMES, DEFAULT_LAYOUT, FrameLayout, check_layout

log = logging.getLogger(__name__)

Interface = Literal["udp_multicast", "socketcan", "virtual"]
INTERFACES: tuple[str, ...] = ("udp_multicast", "socketcan", "virtual")

_PORT_BASE = 20000
_PORT_BLOCKS = 3000  # 4 ports each -> 20000..31999
_IPV6_MULTICAST_ALL = getattr(socket, "IPV6_MULTICAST_ALL", 29)  # linux/in6.h


@dataclass(frozen=True)
class UdpChannel:
    """Multicast group (interface-local IPv6) and UDP port of one bus of one run."""

    group: str
    port: int


def _check_bus(bus: str) -> None:
    if bus not in BUS_NAMES:
        raise ConfigError(f"unknown bus {bus!r}; valid: {BUS_NAMES}")


Side = Literal["both", "master", "drive"]
SIDES = ("both", "master", "drive")


def udp_channel(run_id: str, bus: str, direction: str = "") -> UdpChannel:
    """The udp_multicast group and port for ``bus`` of run ``run_id`` (see module doc).

    ``direction`` ("m2d", "d2m" or "" for the shared group) selects the group of one
    direction of the split buses (see :func:`open_run_bus`); the port is the bus's.
    """
    _check_bus(bus)
    h = hashlib.sha256(f"{run_id}/{bus}{'/' + direction if direction else ''}".encode()).digest()
    group = ipaddress.IPv6Address(b"\xff\x11" + bytes(6) + h[-8:])
    block = int.from_bytes(hashlib.sha256(run_id.encode()).digest()[:8], "big") % _PORT_BLOCKS
    return UdpChannel(str(group), _PORT_BASE + 4 * block + BUS_NAMES.index(bus))


def virtual_channel(run_id: str, bus: str) -> str:
    """The python-can ``virtual`` channel name for ``bus`` of run ``run_id``."""
    _check_bus(bus)
    return f"rollerwalk/{run_id}/{bus}"


class _LocalUdpMulticastBus(UdpMulticastBus):
    """UdpMulticastBus with hop limit 0, per-socket group filtering and own-echo removal."""

    def __init__(self, channel: str, port: int, fd: bool, **kwargs: Any) -> None:
        addr = ipaddress.ip_address(channel)
        if not (addr.version == 6 and addr.is_multicast and (addr.packed[1] & 0x0F) == 1):
            raise ConfigError(f"udp_multicast channel must be an interface-local IPv6 group (ff?1::/16), "
                              f"got {channel!r}: test/sim traffic must not leave the host")
        super().__init__(channel=channel, port=port, hop_limit=0, fd=fd, **kwargs)
        self._token = f"rw-{secrets.token_hex(8)}"
        self._group = channel
        try:
            sock = self._multicast._socket  # private in python-can 4.6; see module doc
            sock.setsockopt(socket.IPPROTO_IPV6, _IPV6_MULTICAST_ALL, 0)
        except (AttributeError, OSError) as exc:
            log.warning("could not set IPV6_MULTICAST_ALL=0 on %s: %s (port still isolates runs)",
                        channel, exc)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        tagged = copy.copy(msg)
        tagged.channel = self._token
        super().send(tagged, timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        msg, filtered = super()._recv_internal(timeout)
        if msg is None:
            return None, filtered
        if msg.channel == self._token:
            return None, False  # our own datagram, looped back by the kernel
        msg.channel = self._group
        return msg, filtered


class _SplitUdpBus(can.BusABC):
    """One side of an emulated bus that sends on its direction's group and listens on
    the other's, so it never receives its own frames back.

    Why: the kernel loops every multicast datagram back to every joined socket on the
    host, so with one shared group each side spent a full receive (syscall, unpack,
    discard) on each of its own frames -- more than half of the master's receives.

    Fast path (a lockstep tick moves 36 frames through each side): :meth:`send` packs the
    datagram python-can's udp_multicast interface would (the same msgpack record, so
    any python-can peer reads it) and writes it to the socket itself, and :meth:`drain`
    reads every waiting datagram with non-blocking receives, filtering by id in a set,
    instead of a select, a recvmsg and a filter loop per frame. Both fall back to
    python-can where its private socket attributes are missing.
    """

    def __init__(self, tx: _LocalUdpMulticastBus, rx: _LocalUdpMulticastBus,
                 can_filters: list[dict[str, Any]] | None,
                 rx_ids: Collection[int] | None = None) -> None:
        self._tx, self._rx = tx, rx
        super().__init__(channel=rx._group, can_filters=can_filters)
        try:  # the sending socket need not hear its own group at all
            sock = tx._multicast._socket  # private in python-can 4.6
            mreq = ipaddress.IPv6Address(tx._group).packed + struct.pack("@I", 0)
            sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_LEAVE_GROUP, mreq)
        except (AttributeError, OSError) as exc:
            log.debug("could not leave the send group %s: %s", tx._group, exc)
        self._rx_ids = None if rx_ids is None else frozenset(rx_ids)
        try:  # private in python-can 4.6
            self._tx_sock = tx._multicast._socket
            self._tx_dest = tx._multicast._send_destination
            self._rx_sock = rx._multicast._socket
            self._rx_max = int(rx._multicast.max_buffer)
            self._fast = msgpack is not None and tx._multicast._last_send_timeout is None
        except AttributeError:
            self._fast = False
        self._fd = rx.protocol is can.CanProtocol.CAN_FD
        self.malformed = 0  # datagrams that are no python-can frame

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if not self._fast or timeout is not None or (msg.is_fd and not self._fd):
            self._tx.send(msg, timeout)
            return
        data = msgpack.packb({
            "timestamp": msg.timestamp, "arbitration_id": msg.arbitration_id,
            "is_extended_id": msg.is_extended_id, "is_remote_frame": msg.is_remote_frame,
            "is_error_frame": msg.is_error_frame, "channel": self._tx._token, "dlc": msg.dlc,
            "data": msg.data, "is_fd": msg.is_fd, "bitrate_switch": msg.bitrate_switch,
            "error_state_indicator": msg.error_state_indicator}, use_bin_type=True)
        try:
            if self._tx_sock.sendto(data, self._tx_dest) < len(data):
                raise can.CanTimeoutError()
        except OSError as error:
            raise can.CanOperationError("failed to send via socket") from error

    def drain(self) -> list[can.Message]:
        """Every frame waiting in the socket now (never blocks), filtered by id."""
        if not self._fast:
            out = []
            while (msg := self.recv(timeout=0.0)) is not None:
                out.append(msg)
            return out
        out, ids, group = [], self._rx_ids, self._rx._group
        recv, size, flags = self._rx_sock.recv, self._rx_max, socket.MSG_DONTWAIT
        stamp = None
        while True:
            try:
                data = recv(size, flags)
            except (BlockingIOError, InterruptedError):
                break
            if stamp is None:
                stamp = time.time()  # receive time, wall clock (as python-can's)
            try:
                d = msgpack.unpackb(data, raw=False)
                if ids is not None and (d["is_extended_id"] or d["arbitration_id"] not in ids):
                    continue
                if d["is_fd"] and not self._fd:
                    continue
                d["timestamp"], d["channel"] = stamp, group
                msg = can.Message(check=True, **d)
            except Exception as exc:  # a foreign datagram on our port: not a frame
                self.malformed += 1
                if self.malformed <= 10:
                    log.warning("%s: dropped a datagram that is no CAN frame: %r", group, exc)
                continue
            out.append(msg)
        return out

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        msg, _ = self._rx._recv_internal(timeout)
        return msg, False  # python-can applies this bus's filters

    def fileno(self) -> int:
        return self._rx.fileno()

    def shutdown(self) -> None:
        super().shutdown()
        self._tx.shutdown()
        self._rx.shutdown()


def _id_filters(rx_ids: Collection[int] | None) -> list[dict[str, Any]] | None:
    if rx_ids is None:
        return None
    return [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in sorted(rx_ids)]


@contextmanager
def open_bus(
    interface: Interface,
    channel: str,
    fd: bool,
    *,
    port: int | None = None,
    rx_ids: Collection[int] | None = None,
    bitrate: int = 1_000_000,
    data_bitrate: int = 5_000_000,
    **kwargs: Any,
) -> Iterator[can.BusABC]:
    """A python-can bus that is shut down on exit (also on error; shutdown is idempotent).

    ``channel``: a virtual channel name, an interface-local IPv6 multicast group
    (udp_multicast, ``port`` required) or a SocketCAN device. ``fd`` enables CAN FD.
    ``rx_ids``: if given, only these 11-bit ids are received (python-can filters).
    ``bitrate``/``data_bitrate`` in bit/s are only meaningful for real hardware and
    are not passed to the emulated interfaces. Own frames are never received.
    """
    if interface not in INTERFACES:
        raise ConfigError(f"unknown CAN interface {interface!r}; valid: {INTERFACES}")
    filters = _id_filters(rx_ids)
    bus: can.BusABC
    try:
        if interface == "udp_multicast":
            if port is None:
                raise ConfigError("udp_multicast needs a port (see udp_channel())")
            bus = _LocalUdpMulticastBus(channel, port, fd, can_filters=filters, **kwargs)
        elif interface == "virtual":
            kwargs.setdefault("preserve_timestamps", True)  # keep the sender's sim-time stamps
            bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False,
                          protocol=can.CanProtocol.CAN_FD if fd else can.CanProtocol.CAN_20,
                          can_filters=filters, **kwargs)
        else:
            bus = can.Bus(interface="socketcan", channel=channel, fd=fd, receive_own_messages=False,
                          can_filters=filters, **kwargs)
    except can.CanError as exc:
        raise ConfigError(f"cannot open {interface} bus on {channel!r}: {exc}") from exc
    try:
        yield bus
    finally:
        bus.shutdown()


@contextmanager
def open_run_bus(
    interface: Interface,
    run_id: str,
    bus: str,
    *,
    fd: bool = True,
    rx_ids: Collection[int] | None = None,
    side: Side = "both",
    **kwargs: Any,
) -> Iterator[can.BusABC]:
    """:func:`open_bus` on the channel of ``bus`` (LF, RF, LH, RH) for run ``run_id``.

    For socketcan the channel is ``kwargs["channel"]`` (the devices are real).
    ``side`` (udp_multicast only): "master" or "drive" open the bus split by direction
    (master-to-drive and drive-to-master groups, :class:`_SplitUdpBus`); "both" the
    single shared group (a tool that listens to everything, tests).
    """
    if side not in SIDES:
        raise ConfigError(f"side={side!r}; valid: {', '.join(SIDES)}")
    if interface == "udp_multicast" and side != "both":
        tx_dir, rx_dir = ("m2d", "d2m") if side == "master" else ("d2m", "m2d")
        tx_ch, rx_ch = udp_channel(run_id, bus, tx_dir), udp_channel(run_id, bus, rx_dir)
        try:
            tx = _LocalUdpMulticastBus(tx_ch.group, tx_ch.port, fd, **kwargs)
        except can.CanError as exc:
            raise ConfigError(f"cannot open udp_multicast bus {bus}: {exc}") from exc
        try:
            rx = _LocalUdpMulticastBus(rx_ch.group, rx_ch.port, fd, **kwargs)
        except BaseException:
            tx.shutdown()
            raise
        split = _SplitUdpBus(tx, rx, _id_filters(rx_ids), rx_ids)
        try:
            yield split
        finally:
            split.shutdown()
        return
    if interface == "udp_multicast":
        ch = udp_channel(run_id, bus)
        cm = open_bus(interface, ch.group, fd, port=ch.port, rx_ids=rx_ids, **kwargs)
    elif interface == "virtual":
        cm = open_bus(interface, virtual_channel(run_id, bus), fd, rx_ids=rx_ids, **kwargs)
    else:
        _check_bus(bus)
        channel = kwargs.pop("channel", None)
        if channel is None:
            raise ConfigError("socketcan needs channel=<device> for each bus")
        cm = open_bus(interface, channel, fd, rx_ids=rx_ids, **kwargs)
    with cm as b:
        yield b


def mission_layout(can_cfg: dict[str, Any]) -> FrameLayout:
    """The cyclic frame layout a mission's ``can`` section asks for (``layout``)."""
    return check_layout(str(can_cfg.get("layout", DEFAULT_LAYOUT)))


def open_mission_bus(can_cfg: dict[str, Any], run_id: str, bus: str, side: Side,
                     rx_ids: Collection[int] | None = None) -> Any:
    """:func:`open_run_bus` as a mission's ``can`` section asks (interface, channels)."""
    interface = can_cfg.get("interface", "udp_multicast")
    kwargs: dict[str, Any] = {}
    if interface == "socketcan":
        kwargs["channel"] = can_cfg["channels"][bus]
    return open_run_bus(interface, run_id, bus, rx_ids=rx_ids, side=side, **kwargs)
