"""Tether emulator: a forwarding proxy between the vehicle's and the station's Zenoh sessions.

The station connects to the tether's *listen* locator, the tether connects on to
the vehicle's *forward* locator, and forwards bytes both ways, so it works for
plain TCP, TLS (it never looks inside) and UDP.

Impairments (``Impairment``):

- latency and jitter: every chunk (TCP) or datagram (UDP) is released
  ``latency_ms +/- jitter_ms`` after it arrived; on TCP order is kept, as TCP would.
- bandwidth cap: each direction is serialised at ``bandwidth_kbit_s``.
- loss: on UDP, each datagram is dropped with probability ``loss``; on TCP
  (which cannot lose bytes) each chunk stalls its direction for ``stall_ms``
  with probability ``loss``, and ``reset_rate_hz`` resets connections at random
  (Poisson), which Zenoh sees as a lost link and reconnects.
- cut / restore: while cut, nothing passes (bytes are held on TCP, datagrams
  dropped on UDP) and new connections are refused.  A cut longer than the Zenoh
  lease makes both sessions close the link (presence lost); on restore they
  reconnect.  ``cut(reset=True)`` also closes every open connection at once.

Control: the ``Tether`` methods, or a line-based control socket (``ControlServer``)
speaking ``cut``, ``cut reset``, ``restore``, ``set key=value ...``, ``stats``
and ``quit``, answered with one JSON line each; or a ``schedule`` of
``(t_s, action)`` pairs run from start.
"""
from __future__ import annotations

import asyncio
import json
import random
import threading
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Callable

from hil.errors import ConfigError, LinkError

_TCP_LIKE = ("tcp", "tls")


@dataclass(frozen=True)
class Impairment:
    """What the tether does to the traffic (see the module docstring)."""

    latency_ms: float = 0.0
    jitter_ms: float = 0.0
    bandwidth_kbit_s: float | None = None
    loss: float = 0.0
    stall_ms: float = 200.0
    reset_rate_hz: float = 0.0

    def __post_init__(self) -> None:
        checks = [
            ("latency_ms", self.latency_ms, 0.0, 60_000.0),
            ("jitter_ms", self.jitter_ms, 0.0, 60_000.0),
            ("loss", self.loss, 0.0, 1.0),
            ("stall_ms", self.stall_ms, 0.0, 60_000.0),
            ("reset_rate_hz", self.reset_rate_hz, 0.0, 100.0),
        ]
        if self.bandwidth_kbit_s is not None:
            checks.append(("bandwidth_kbit_s", self.bandwidth_kbit_s, 1.0, 10_000_000.0))
        for name, value, lo, hi in checks:
            if not lo <= value <= hi:
                raise ConfigError(f"tether {name}: expected {lo:g}..{hi:g}, but got {value!r}")


@dataclass(frozen=True)
class Locator:
    proto: str
    host: str
    port: int

    @classmethod
    def parse(cls, text: str) -> "Locator":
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
    bytes_up: int = 0          # station -> vehicle
    bytes_down: int = 0        # vehicle -> station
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
    ) -> None:
        self.listen = Locator.parse(listen)
        self.forward = Locator.parse(forward)
        if (self.listen.proto == "udp") != (self.forward.proto == "udp"):
            raise ConfigError(f"tether: listen {listen!r} and forward {forward!r} must both be UDP or both TCP/TLS")
        self._imp = impairment
        self._rng = random.Random(seed)
        self._schedule = sorted(schedule or [])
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
    def start(self) -> "Tether":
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

    def __enter__(self) -> "Tether":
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
        return self._imp

    def set_impairment(self, impairment: Impairment) -> None:
        self._imp = impairment

    def cut(self, reset: bool = False) -> None:
        self._call(self._cut(reset))

    def restore(self) -> None:
        self._call(self._restore())

    def command(self, line: str) -> dict[str, Any]:
        """Apply one control-socket command line; returns the JSON-able answer."""
        words = line.split()
        if not words:
            raise ConfigError("tether control: expected a command, but got an empty line")
        verb, args = words[0], words[1:]
        if verb == "cut":
            self.cut(reset=args == ["reset"])
        elif verb == "restore":
            self.restore()
        elif verb == "set":
            changes: dict[str, Any] = {}
            for a in args:
                name, eq, value = a.partition("=")
                if not eq or name not in Impairment.__dataclass_fields__:
                    raise ConfigError(
                        f"tether control: expected key=value with key in {sorted(Impairment.__dataclass_fields__)}, but got {a!r}"
                    )
                changes[name] = None if value in ("", "none") else float(value)
            self.set_impairment(replace(self._imp, **changes))
        elif verb != "stats":
            raise ConfigError(f"tether control: expected cut|cut reset|restore|set|stats, but got {verb!r}")
        return {"ok": True, "cut": self.is_cut, "impairment": asdict(self._imp), "stats": asdict(self.stats)}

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
            if action.startswith("cut"):
                await self._cut(reset=action == "cut reset")
            elif action == "restore":
                await self._restore()
            else:
                raise ConfigError(f"tether schedule: expected cut|cut reset|restore, but got {action!r}")

    async def _resetter(self) -> None:
        while True:
            rate = self._imp.reset_rate_hz
            if rate <= 0:
                await asyncio.sleep(0.1)
                continue
            await asyncio.sleep(self._rng.expovariate(rate))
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

    def delay_s(self) -> float:
        imp = self._imp
        d = imp.latency_ms
        if imp.jitter_ms:
            d += self._rng.uniform(-imp.jitter_ms, imp.jitter_ms)
        return max(0.0, d) / 1000.0

    def tx_time_s(self, nbytes: int) -> float:
        bw = self._imp.bandwidth_kbit_s
        return 0.0 if not bw else nbytes * 8.0 / (bw * 1000.0)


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
                now = loop.time()
                release = max(now + tether.delay_s(), last)
                imp = tether.impairment
                if imp.loss and tether._rng.random() < imp.loss:
                    tether.stats.stalls += 1
                    release += imp.stall_ms / 1000.0
                release += tether.tx_time_s(len(data))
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
        self.front = transport  # type: ignore[assignment]
        return transport.get_extra_info("sockname")[1]

    def close(self) -> None:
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
        if not t._open.is_set() or (t.impairment.loss and t._rng.random() < t.impairment.loss):
            t.stats.datagrams_dropped += 1
            return
        loop = asyncio.get_running_loop()
        now = loop.time()
        release = now + t.delay_s()
        tx = t.tx_time_s(len(data))
        if tx:
            release = max(release, self.last_release[direction]) + tx
            self.last_release[direction] = release
        loop.call_at(release, self._deliver, data, addr, direction)

    def _deliver(self, data: bytes, addr: Any, direction: str) -> None:
        t = self.tether
        assert t._open is not None
        if not t._open.is_set():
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
        self.backs[addr] = transport  # type: ignore[assignment]
        transport.sendto(first)
        self.tether.stats.bytes_up += len(first)
        fut.set_result(transport)


class ControlServer:
    """Line-based control socket for a running Tether: one JSON answer per line."""

    def __init__(self, tether: Tether, host: str = "127.0.0.1", port: int = 0) -> None:
        self.tether = tether
        self.host = host
        self.port = port
        self._server: asyncio.base_events.Server | None = None
        self.on_quit: Callable[[], None] | None = None

    def start(self) -> int:
        async def start() -> int:
            self._server = await asyncio.start_server(self._client, self.host, self.port)
            self.tether._servers.append(self._server)
            return self._server.sockets[0].getsockname()[1]

        self.port = self.tether._call(start())
        return self.port

    async def _client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            while line := await reader.readline():
                text = line.decode(errors="replace").strip()
                if text == "quit":
                    writer.write(b'{"ok": true, "quit": true}\n')
                    await writer.drain()
                    if self.on_quit is not None:
                        self.on_quit()
                    break
                try:
                    # run in a worker thread: command() calls back into this loop
                    answer = await asyncio.to_thread(self.tether.command, text)
                except (ConfigError, ValueError) as err:
                    answer = {"ok": False, "error": str(err)}
                writer.write((json.dumps(answer) + "\n").encode())
                await writer.drain()
        finally:
            writer.close()


def control(host: str, port: int, line: str, timeout_s: float = 5.0) -> dict[str, Any]:
    """Send one command line to a tether's control socket and return its JSON answer."""
    import socket

    with socket.create_connection((host, port), timeout=timeout_s) as sock:
        sock.sendall(line.encode() + b"\n")
        buf = b""
        while not buf.endswith(b"\n"):
            chunk = sock.recv(65536)
            if not chunk:
                break
            buf += chunk
    try:
        return json.loads(buf)
    except json.JSONDecodeError as err:
        raise LinkError(f"tether control: expected one JSON line, but got {buf[:80]!r}") from err
