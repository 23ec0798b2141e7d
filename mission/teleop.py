"""``rollerwalk teleop``: drive a running mission live with velocity commands.

Attaches to the run through its folder (``zenoh.json5`` and the run id in
``context.json``), publishes ``VelocityCommand`` on the run's teleop key at a fixed
rate for a given time, then a zero command. The locomotion loop uses a command while
it is fresh (``controller.teleop_timeout_s``, wall time) and falls back to the
mission's script when they stop.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import zenoh

from controller.loop_shell import teleop_key
from rwlink.codec import Codec, encode
from rwlink.errors import ConfigError, DecodeError
from rwlink.messages import VelocityCommand


def run_identity(run_dir: Path) -> tuple[str, zenoh.Config]:
    """(run id, Zenoh config) of a run folder; ConfigError if it is not one."""
    ctx, cfg = run_dir / "context.json", run_dir / "zenoh.json5"
    if not ctx.is_file() or not cfg.is_file():
        raise ConfigError(f"{run_dir}: not a run folder (needs context.json and zenoh.json5)")
    return str(json.loads(ctx.read_text())["run_id"]), zenoh.Config.from_file(str(cfg))


def drive(run_dir: Path, forward_mps: float, yaw_rate_radps: float, duration_s: float,
          rate_hz: float = 20.0) -> int:
    """Publish the command for ``duration_s`` (wall) at ``rate_hz``; returns messages sent.

    Raises:
        ConfigError: not a run folder, or a command outside the schema's limits.
    """
    try:
        cmd = VelocityCommand(float(forward_mps), float(yaw_rate_radps))
        Codec(VelocityCommand).decode(encode(cmd))  # the schema's bounds apply on decode
    except (DecodeError, ValueError) as e:
        raise ConfigError(f"teleop command rejected: {e}") from None
    run_id, cfg = run_identity(run_dir)
    sent = 0
    payload = encode(cmd)
    with zenoh.open(cfg) as session:
        pub = session.declare_publisher(teleop_key(run_id))
        try:
            t_end = time.monotonic() + duration_s
            while time.monotonic() < t_end:
                pub.put(payload)
                sent += 1
                time.sleep(1.0 / rate_hz)
            pub.put(encode(VelocityCommand(0.0, 0.0)))
            sent += 1
        finally:
            pub.undeclare()
    return sent
