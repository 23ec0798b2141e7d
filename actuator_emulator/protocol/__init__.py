"""The rollerwalk CAN protocol: DBC, codec, bus-load budget, bus opening, logging."""

from .buses import UdpChannel, open_bus, open_run_bus, udp_channel, virtual_channel
from .canlog import CanRunLog, log_path, read_log
from .codec import (
    BASE_IDS,
    BUS_KINDS,
    BUS_NAMES,
    DEFAULT_LAYOUT,
    DRIVE_NAMES,
    FRAME_LAYOUTS,
    CanCodec,
    DecodedFrame,
    EncodeError,
    FrameKind,
    FrameLayout,
    check_layout,
    drive_node,
    joint_index,
    load_dbc_text,
)

__all__ = [
    "BASE_IDS", "BUS_KINDS", "BUS_NAMES", "DEFAULT_LAYOUT", "DRIVE_NAMES", "FRAME_LAYOUTS",
    "FrameLayout", "check_layout", "CanCodec", "CanRunLog", "DecodedFrame", "EncodeError",
    "FrameKind", "UdpChannel", "drive_node", "joint_index", "load_dbc_text", "log_path", "open_bus",
    "open_run_bus", "read_log", "udp_channel", "virtual_channel",
]
