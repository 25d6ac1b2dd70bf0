"""Tether emulator: the asyncio relay between the vehicle's and the station's Zenoh sessions.

The station connects to the tether's *listen* locator, the tether connects on to the vehicle's
*forward* locator, and forwards bytes both ways, so it works for plain TCP, TLS (it never looks
inside) and UDP.  What happens to each chunk or datagram (latency, jitter, loss, bandwidth) is
decided by the pure model in drivers/link/impairment.py; this module only moves bytes and holds
the cut state:

- cut / restore: while cut, nothing passes (bytes are held on TCP, datagrams dropped on UDP) and
  new connections are refused.  A cut longer than the Zenoh lease makes both sessions close the
  link (presence lost); on restore they reconnect.  ``cut(reset=True)`` also closes every open
  connection at once.
- random resets (TCP, ``reset_rate_hz``), which Zenoh sees as a lost link and reconnects.

Control: the ``Tether`` methods, a ``schedule`` of ``(t_s, action)`` pairs run from start, or the
line-based control socket of drivers/link/tether_control.py.
"""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any

from drivers.errors import ConfigError, LinkError
from drivers.link import addresses
from drivers.link.impairment import Impairment, ImpairmentModel, check_schedule

_TCP_LIKE = ("tcp", "tls")


@dataclass(frozen=True)
class Locator:
    proto: str
    host: str
    port: int

    @classmethod
    def parse(cls, text: str) -> Locator:
        proto, sep, addr = text.partition("/")
        host, colon, port = addr.rpartition(":")
        if not sep or proto not in (*_TCP_LIKE, "udp") or not colon or not port.isdigit() or not host:
            raise ConfigError(f"tether locator: expected '<tcp|tls|udp>/<host>:<port>', but got {text!r}")
        return cls(proto, host.strip("[]"), int(port))

    def __str__(self) -> str:
        return f"{self.proto}/{self.host}:{self.port}"


@dataclass
class TetherStats:
    connections: int = 0
    refused: int = 0
    resets: int = 0
    bytes_up: int = 0  # station -> vehicle
    bytes_down: int = 0  # vehicle -> station
    datagrams_dropped: int = 0
    stalls: int = 0


class Tether:
    """The proxy, run on its own asyncio loop in a background thread.

    Failures of the background loop are kept and re-raised as LinkError by
    ``check()`` (and by ``stop()``), never swallowed.
    """

    def __init__(
        self,
        listen: str,
        forward: str,
        impairment: Impairment = Impairment(),
        *,
        seed: int | None = None,
        schedule: list[tuple[float, str]] | None = None,
        allow_lan: bool = False,
    ) -> None:
        self.listen = Locator.parse(listen)
        # loopback only unless --allow-lan (drivers/link/addresses.py); the forward side only connects
        addresses.check_listen_host(self.listen.host, f"tether listen locator {listen!r}", allow_lan)
        self.forward = Locator.parse(forward)
        if (self.listen.proto == "udp") != (self.forward.proto == "udp"):
            raise ConfigError(f"tether: listen {listen!r} and forward {forward!r} must both be UDP or both TCP/TLS")
        self.model = ImpairmentModel(impairment, seed)
        self._schedule = check_schedule(schedule or [])
        self.stats = TetherStats()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        self._port: int | None = None
        self._open: asyncio.Event | None = None  # set = not cut
        self._pairs: set[_Pair] = set()
        self._server: asyncio.base_events.Server | None = None
        self._udp: _UdpRelay | None = None
        self._tasks: set[asyncio.Task[Any]] = set()
        self._servers: list[asyncio.base_events.Server] = []  # control servers, closed on stop

    # ----------------------------------------------------------------- lifecycle
    def start(self) -> Tether:
        ready = threading.Event()

        def main() -> None:
            loop = asyncio.new_event_loop()
            self._loop = loop
            loop.set_exception_handler(lambda _l, ctx: self._fail(ctx.get("exception") or RuntimeError(ctx["message"])))
            ready.set()
            loop.run_forever()
            loop.close()

        self._thread = threading.Thread(target=main, name=f"tether {self.listen}->{self.forward}", daemon=True)
        self._thread.start()
        ready.wait()
        self._call(self._start())
        return self

    def stop(self) -> None:
        if self._loop is None or self._thread is None:
            return
        if self._loop.is_running():
            try:
                self._call(self._stop())
            finally:
                self._loop.call_soon_threadsafe(self._loop.stop)
                self._thread.join(5)
        self._loop = None
        self.check()

    def __enter__(self) -> Tether:
        return self.start()

    def __exit__(self, *_exc: object) -> None:
        self.stop()

    def check(self) -> None:
        """Raise the background loop's failure, if any."""
        if self._error is not None:
            raise LinkError(f"tether {self.listen}->{self.forward} failed: {self._error}") from self._error

    @property
    def endpoint(self) -> str:
        """The listen locator with the actual port (for the station's connect)."""
        if self._port is None:
            raise LinkError("tether not started")
        return f"{self.listen.proto}/{self.listen.host}:{self._port}"

    # ------------------------------------------------------------------- control
    @property
    def is_cut(self) -> bool:
        return self._open is not None and not self._open.is_set()

    @property
    def impairment(self) -> Impairment:
        return self.model.impairment

    def set_impairment(self, impairment: Impairment) -> None:
        self.model.impairment = impairment

    def cut(self, reset: bool = False) -> None:
        self._call(self._cut(reset))

    def restore(self) -> None:
        self._call(self._restore())

    def serve(
        self, client: Callable[[asyncio.StreamReader, asyncio.StreamWriter], Awaitable[None]], host: str, port: int
    ) -> int:
        """Start a TCP server for ``client`` on the tether's loop, closed with the tether; its port."""

        async def start() -> int:
            server = await asyncio.start_server(client, host, port)
            self._servers.append(server)
            return int(server.sockets[0].getsockname()[1])

        return int(self._call(start()))

    # ------------------------------------------------------------ loop internals
    def _call(self, coro: Any) -> Any:
        if self._loop is None:
            raise LinkError("tether not started")
        return asyncio.run_coroutine_threadsafe(coro, self._loop).result(10)

    def _fail(self, err: BaseException) -> None:
        if self._error is None:
            self._error = err

    def _spawn(self, coro: Any) -> asyncio.Task[Any]:
        task = asyncio.get_running_loop().create_task(coro)
        self._tasks.add(task)

        def done(t: asyncio.Task[Any]) -> None:
            self._tasks.discard(t)
            if not t.cancelled() and t.exception() is not None:
                self._fail(t.exception())  # type: ignore[arg-type]

        task.add_done_callback(done)
        return task

    async def _start(self) -> None:
        self._open = asyncio.Event()
        self._open.set()
        if self.listen.proto == "udp":
            self._udp = _UdpRelay(self)
            self._port = await self._udp.start()
        else:
            self._server = await asyncio.start_server(self._accept, self.listen.host, self.listen.port)
            self._port = self._server.sockets[0].getsockname()[1]
            self._spawn(self._resetter())  # idle until reset_rate_hz > 0
        if self._schedule:
            self._spawn(self._run_schedule())

    async def _stop(self) -> None:
        for server in [self._server, *self._servers]:
            if server is not None:
                server.close()
        for pair in list(self._pairs):
            pair.close()
        if self._udp is not None:
            self._udp.close()
        for task in list(self._tasks):
            task.cancel()
        await asyncio.sleep(0)

    async def _cut(self, reset: bool) -> None:
        assert self._open is not None
        self._open.clear()
        if reset:
            for pair in list(self._pairs):
                self.stats.resets += 1
                pair.close()

    async def _restore(self) -> None:
        assert self._open is not None
        if self._udp is not None:
            self._udp.forget()  # a restored tether carries new flows: fresh upstream sockets
        self._open.set()

    async def _run_schedule(self) -> None:
        t0 = time.monotonic()
        for t_s, action in self._schedule:
            await asyncio.sleep(max(0.0, t0 + t_s - time.monotonic()))
            if action == "restore":
                await self._restore()
            else:  # "cut" | "cut reset" (check_schedule allowed nothing else)
                await self._cut(reset=action == "cut reset")

    async def _resetter(self) -> None:
        while True:
            wait_s = self.model.next_reset_in_s()
            if wait_s is None:
                await asyncio.sleep(0.1)
                continue
            await asyncio.sleep(wait_s)
            for pair in list(self._pairs):
                self.stats.resets += 1
                pair.close()

    async def _accept(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        assert self._open is not None
        if not self._open.is_set():
            self.stats.refused += 1
            writer.transport.abort()
            return
        try:
            up_reader, up_writer = await asyncio.open_connection(self.forward.host, self.forward.port)
        except OSError:
            self.stats.refused += 1
            writer.transport.abort()
            return
        self.stats.connections += 1
        pair = _Pair(self, writer, up_writer)
        self._pairs.add(pair)
        pair.tasks = [
            self._spawn(pair.pump(reader, up_writer, "up")),
            self._spawn(pair.pump(up_reader, writer, "down")),
        ]


@dataclass(eq=False)
class _Pair:
    """One proxied TCP connection: station side and vehicle side."""

    tether: Tether
    down_writer: asyncio.StreamWriter
    up_writer: asyncio.StreamWriter
    tasks: list[asyncio.Task[Any]] = field(default_factory=list)
    closed: bool = False

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self.tether._pairs.discard(self)
        for w in (self.down_writer, self.up_writer):
            w.transport.abort()
        for t in self.tasks:
            if t is not asyncio.current_task():
                t.cancel()

    async def pump(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter, direction: str) -> None:
        tether = self.tether
        loop = asyncio.get_running_loop()
        queue: asyncio.Queue[tuple[float, bytes]] = asyncio.Queue()

        async def sender() -> None:
            assert tether._open is not None
            while True:
                release, data = await queue.get()
                wait = release - loop.time()
                if wait > 0:
                    await asyncio.sleep(wait)
                await tether._open.wait()  # held while cut
                try:
                    writer.write(data)
                    await writer.drain()
                except (ConnectionError, OSError):  # the other side went: close the pair
                    self.close()
                    return
                if direction == "up":
                    tether.stats.bytes_up += len(data)
                else:
                    tether.stats.bytes_down += len(data)

        send_task = tether._spawn(sender())
        self.tasks.append(send_task)
        last = 0.0
        try:
            while True:
                data = await reader.read(65536)
                if not data:
                    break
                release, stalled = tether.model.chunk_release_s(loop.time(), last, len(data))
                if stalled:
                    tether.stats.stalls += 1
                last = release
                queue.put_nowait((release, data))
            while not queue.empty():  # let what was read go out before closing
                await asyncio.sleep(0.01)
        except (ConnectionError, OSError):
            pass
        finally:
            self.close()


class _UdpRelay:
    """UDP mode: one upstream socket per station-side address."""

    def __init__(self, tether: Tether) -> None:
        self.tether = tether
        self.front: asyncio.DatagramTransport | None = None
        self.closed = False
        self.backs: dict[Any, asyncio.DatagramTransport | asyncio.Future[Any]] = {}
        self.last_release = {"up": 0.0, "down": 0.0}

    async def start(self) -> int:
        loop = asyncio.get_running_loop()
        relay = self

        class Front(asyncio.DatagramProtocol):
            def datagram_received(self, data: bytes, addr: Any) -> None:
                relay.received(data, addr, "up")

        transport, _ = await loop.create_datagram_endpoint(
            Front, local_addr=(self.tether.listen.host, self.tether.listen.port)
        )
        self.front = transport
        return transport.get_extra_info("sockname")[1]

    def close(self) -> None:
        self.closed = True  # datagrams still held by the delay model are dropped, not sent on closed sockets
        if self.front is not None:
            self.front.close()
        self.forget()

    def forget(self) -> None:
        backs, self.backs = self.backs, {}
        for back in backs.values():
            if isinstance(back, asyncio.Future):
                back.cancel()
            else:
                back.close()

    def received(self, data: bytes, addr: Any, direction: str) -> None:
        t = self.tether
        assert t._open is not None
        if not t._open.is_set() or t.model.lost():
            t.stats.datagrams_dropped += 1
            return
        loop = asyncio.get_running_loop()
        release = t.model.datagram_release_s(loop.time(), self.last_release[direction], len(data))
        self.last_release[direction] = release
        loop.call_at(release, self._deliver, data, addr, direction)

    def _deliver(self, data: bytes, addr: Any, direction: str) -> None:
        t = self.tether
        assert t._open is not None
        if not t._open.is_set() or self.closed:
            # a cut, or the relay closed while the datagram waited out its latency (a tether
            # stopped mid-traffic failed on the closed socket: 'NoneType' has no 'sendto')
            t.stats.datagrams_dropped += 1
            return
        if direction == "down":
            assert self.front is not None
            self.front.sendto(data, addr)
            t.stats.bytes_down += len(data)
            return
        back = self.backs.get(addr)
        if back is None:
            fut = asyncio.get_running_loop().create_future()
            self.backs[addr] = fut
            t._spawn(self._open_back(addr, fut, data))
        elif isinstance(back, asyncio.Future):  # upstream socket still opening: queue behind it
            back.add_done_callback(lambda f: f.result().sendto(data) if not f.cancelled() else None)
        else:
            back.sendto(data)
            t.stats.bytes_up += len(data)

    async def _open_back(self, addr: Any, fut: asyncio.Future[Any], first: bytes) -> None:
        loop = asyncio.get_running_loop()
        relay = self

        class Back(asyncio.DatagramProtocol):
            def datagram_received(self, data: bytes, _src: Any) -> None:
                relay.received(data, addr, "down")

        transport, _ = await loop.create_datagram_endpoint(
            Back, remote_addr=(self.tether.forward.host, self.tether.forward.port)
        )
        self.tether.stats.connections += 1
        self.backs[addr] = transport
        transport.sendto(first)
        self.tether.stats.bytes_up += len(first)
        fut.set_result(transport)
