"""Echo peer for the Zenoh round-trip benchmark: ping -> pong until 'quit'."""

from __future__ import annotations

import sys
import threading

from rwlink.session import ZenohSettings, open_session


def main(endpoint: str, prefix: str) -> None:
    done = threading.Event()
    with open_session(ZenohSettings(connect=(endpoint,))) as s:
        pub = s.declare_publisher(f"{prefix}/pong", express=True)

        def on_ping(sample) -> None:  # noqa: ANN001
            b = sample.payload.to_bytes()
            if b == b"quit":
                done.set()
            else:
                pub.put(b)

        sub = s.declare_subscriber(f"{prefix}/ping", on_ping)
        s.put(f"{prefix}/ready", b"1")
        done.wait(120)
        sub.undeclare()
        pub.undeclare()


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
