"""Both sides of the link on one machine (bench, perf, tests): free loopback ports, run-unique ids.

Nothing here leaves 127.0.0.1.  A free port is free when asked: there is a small race until the
session that gets it binds it (Zenoh needs a number, not a bound socket).
"""

from __future__ import annotations

import socket
import uuid


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    """An ephemeral loopback port free right now (``socket.SOCK_DGRAM`` for a UDP locator)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def unique_vehicle_id(prefix: str = "t") -> str:
    """A vehicle id no other run on this machine uses (``<prefix>-<12 hex>``, a valid key part)."""
    return f"{prefix}-{uuid.uuid4().hex[:12]}"
