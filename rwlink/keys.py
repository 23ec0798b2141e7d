"""Key expressions: ``rw/<run>/<host>/<node>/<topic>``.

``<run>`` is a per-launch id, so two launches on one machine never see each
other's keys even if their sessions were ever linked. Ground truth lives only
under ``rw/<run>/world/truth/**``; the robot's own PCs never subscribe there.
"""

from __future__ import annotations

import re

from rwlink.errors import ConfigError

HOSTS = ("world", "lpc", "npc", "apc", "operator")
#: Topics of every node that its shell writes (supervision, the clock's acknowledgement):
#: a node's own code never publishes on them.
RESERVED_TOPICS = ("heartbeat", "alive", "stats", "ack")
_CHUNK = re.compile(r"^[A-Za-z0-9_.\-]+$")


def _check(name: str, value: str) -> str:
    if not _CHUNK.match(value):
        raise ConfigError(
            f"{name}={value!r} is not a valid key chunk (letters, digits, '_', '-', '.')"
        )
    return value


def key(run: str, host: str, node: str, topic: str) -> str:
    """Return the key expression of one topic of one node."""
    if host not in HOSTS:
        raise ConfigError(f"host={host!r} is not one of {', '.join(HOSTS)}")
    return "/".join(("rw", _check("run", run), host, _check("node", node), _check("topic", topic)))


def truth_key(run: str, topic: str) -> str:
    """Ground-truth key: only evaluation, dashboard and scoring may read it."""
    return key(run, "world", "truth", topic)


def run_prefix(run: str) -> str:
    """All keys of one run: ``rw/<run>/**``."""
    return f"rw/{_check('run', run)}/**"
