"""Control of a running tether: the command language, its line-based socket, and a client.

Commands (one per line, each answered with one JSON line): ``cut``, ``cut reset``, ``restore``,
``set key=value ...`` (keys of :class:`drivers.link.impairment.Impairment`), ``stats`` and
``quit``.  ``snorkel-hil tether --control PORT`` serves them on 127.0.0.1:PORT.
"""

from __future__ import annotations

import asyncio
import json
import socket
from collections.abc import Callable
from dataclasses import asdict
from typing import Any

from drivers.errors import ConfigError, LinkError
from drivers.link import addresses
from drivers.link.tether import Tether


def apply_command(tether: Tether, line: str) -> dict[str, Any]:
    """Apply one control command line to ``tether``; the JSON-able answer (cut state,
    impairment, stats).  Raises ConfigError naming what was expected."""
    words = line.split()
    if not words:
        raise ConfigError("tether control: expected a command, but got an empty line")
    verb, args = words[0], words[1:]
    if verb == "cut":
        tether.cut(reset=args == ["reset"])
    elif verb == "restore":
        tether.restore()
    elif verb == "set":
        tether.set_impairment(tether.impairment.with_assignments(args))
    elif verb != "stats":
        raise ConfigError(f"tether control: expected cut|cut reset|restore|set|stats, but got {verb!r}")
    return {"ok": True, "cut": tether.is_cut, "impairment": asdict(tether.impairment), "stats": asdict(tether.stats)}


class ControlServer:
    """Line-based control socket for a running Tether: one JSON answer per line."""

    def __init__(self, tether: Tether, host: str = "127.0.0.1", port: int = 0, *, allow_lan: bool = False) -> None:
        addresses.check_listen_host(host, f"tether control socket {host}:{port}", allow_lan)
        self.tether = tether
        self.host = host
        self.port = port
        self.on_quit: Callable[[], None] | None = None

    def start(self) -> int:
        """Serve on the tether's loop (closed with the tether); the port actually bound."""
        self.port = self.tether.serve(self._client, self.host, self.port)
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
                    # in a worker thread: the Tether's methods call back into this loop
                    answer = await asyncio.to_thread(apply_command, self.tether, text)
                except (ConfigError, ValueError) as err:
                    answer = {"ok": False, "error": str(err)}
                writer.write((json.dumps(answer) + "\n").encode())
                await writer.drain()
        finally:
            writer.close()


def control(host: str, port: int, line: str, timeout_s: float = 5.0) -> dict[str, Any]:
    """Send one command line to a tether's control socket and return its JSON answer."""
    with socket.create_connection((host, port), timeout=timeout_s) as sock:
        sock.sendall(line.encode() + b"\n")
        buf = b""
        while not buf.endswith(b"\n"):
            chunk = sock.recv(65536)
            if not chunk:
                break
            buf += chunk
    try:
        answer: dict[str, Any] = json.loads(buf)
    except json.JSONDecodeError as err:
        raise LinkError(f"tether control: expected one JSON line, but got {buf[:80]!r}") from err
    return answer
