"""Test support: a vehicle session joined to station sessions only through a real Tether (LinkRig),
and ``wait_for`` for polling a condition that has no event to await."""

from __future__ import annotations

import socket
import time
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass, field

import zenoh

from drivers.link.config import LinkConfig, LinkSecurity, open_session
from drivers.link.impairment import Impairment
from drivers.link.loopback import free_port, unique_vehicle_id
from drivers.link.tether import Tether


def wait_for(predicate: Callable[[], bool], timeout_s: float, period_s: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period_s)
    return predicate()


@dataclass
class LinkRig:
    """A vehicle session joined to station sessions only through a Tether; closes all it opened."""

    proto: str = "tcp"
    impairment: Impairment = field(default_factory=Impairment)
    vehicle_security: LinkSecurity | None = None
    vehicle_id: str = field(default_factory=unique_vehicle_id)
    lease_ms: int = 500

    def __post_init__(self) -> None:
        self._stack = ExitStack()
        kind = socket.SOCK_DGRAM if self.proto == "udp" else socket.SOCK_STREAM
        self.vehicle_endpoint = f"{self.proto}/127.0.0.1:{free_port(kind)}"
        self.vehicle: zenoh.Session | None = None
        self.tether: Tether | None = None

    def __enter__(self) -> LinkRig:
        try:
            self.vehicle = self.open("vehicle", listen=(self.vehicle_endpoint,), security=self.vehicle_security)
            self.tether = Tether(f"{self.proto}/127.0.0.1:0", self.vehicle_endpoint, self.impairment, seed=1)
            self._stack.enter_context(self.tether)
        except BaseException:
            self._stack.close()
            raise
        return self

    def open(
        self,
        role: str,
        *,
        listen: tuple[str, ...] = (),
        connect: tuple[str, ...] | None = None,
        security: LinkSecurity | None = None,
    ) -> zenoh.Session:
        """Open a session (default: a connecting one through the tether), closed with the rig."""
        if connect is None:
            connect = () if listen else (self.tether_endpoint,)
        lc = LinkConfig(
            role,
            self.vehicle_id,
            listen=listen,
            connect=connect,  # type: ignore[arg-type]
            lease_ms=self.lease_ms,
            security=security,
        )
        session = open_session(lc)
        self._stack.callback(session.close)
        return session

    @property
    def tether_endpoint(self) -> str:
        assert self.tether is not None
        return self.tether.endpoint

    def __exit__(self, *_exc: object) -> None:
        self._stack.close()
