"""Resource hygiene every test is held to: no leaked child process, thread or NodeIO."""

from __future__ import annotations

import threading
import time

import psutil
import pytest


def _children() -> list[psutil.Process]:
    try:
        return [p for p in psutil.Process().children(recursive=True) if p.is_running()
                and p.status() != psutil.STATUS_ZOMBIE]
    except psutil.NoSuchProcess:
        return []


@pytest.fixture(autouse=True)
def no_leaks():
    from rwlink import session

    threads_before = {t.ident for t in threading.enumerate()}
    yield
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline:
        kids = _children()
        extra = [t for t in threading.enumerate()
                 if t.ident not in threads_before and t.is_alive()]
        if not kids and not extra and not list(session._LIVE):
            return
        time.sleep(0.05)
    for k in _children():
        k.kill()
    assert not _children(), "test leaked child processes"
    assert not extra, f"test leaked threads: {[t.name for t in extra]}"
    assert not list(session._LIVE), "test leaked open NodeIO sessions"
