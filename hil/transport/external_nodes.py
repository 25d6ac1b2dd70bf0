"""Sensor boards in processes of their own: `snorkel-hil world --external-nodes gyro,...` plus one
`snorkel-hil node NAME` per board (issue 3: each node "could run in a process of its own").

Who does what:
- the **world** keeps the plant and decides *when* each board samples (its DBC cycle time on the plant's
  sub-steps) and when faults start and end (scenario schedule, `--fault`, operator faults). For an
  external board it produces no frames; it records, in order, what the board must do this step:
  sample the plant truth (u, v, w, r, depth, psi) at t with step stamp s, send its heartbeat at t,
  set or end a fault (World.set_external / take_external_events);
- the **node process** owns the board: its CAN identity (it sends its own ids, frame_ids_sent_by(NAME)),
  its sensor model and noise, its heartbeat and its fault state (NodeFaults: silence, stuck, noise, bias,
  delay). It builds the same World from the same scenario and seed and uses only its own board of it,
  so its sensor model and noise draw exactly the numbers the world's would (lockstep parity holds);
- the two talk over a **bench-only channel**, not over CAN: UDP datagrams on 127.0.0.1:BENCH_PORT in the
  same network namespace (JSON; floats round-trip exactly). The node says HELLO; the world sends
  STEP(k, events); the node plays them, sends its frames on the CAN bus, then answers DONE(k, n frames);
  at the end the world sends END.

Lockstep frame counting: SYNC(k).frames_in_step must be the number of frames on the bus for step k, or
the vehicle would compute step k before a board's frames arrived. The world sends SYNC(k) only after
every external node answered DONE(k, n) -- and a node answers only after its frames are sent -- and
announces its own frames plus the n's. The vehicle is unchanged: it still counts frames in any order.
A node that does not answer within the lockstep timeout fails the run (LockstepTimeout naming the
node), as a vehicle that does not answer does.
Real time: the world waits for DONE(k) at most `rt_wait_s` (20 ms) and counts what was acknowledged;
a dead or late node is counted 0 and reported once in the world's events; the vehicle then sees the
board's frames stop (stale, lost, safe action) exactly like a silenced board.
Only sensor boards can be external: a thruster board closes its speed loop inside the plant's 10 ms
integration (watchdog, speed command per sub-step), which would need a round trip per sub-step.
"""

from __future__ import annotations

import json
import socket
import time

from hil.errors import LockstepTimeout, SnorkelError
from hil.faults import undo


class NodeReplica:
    """The node process's board: a World built from the same scenario and seed, of which only board
    `name` is used; `play(events)` turns the world's events for one step into that board's frames."""

    def __init__(self, bench, codec, name: str):
        self.world = bench.make_world(codec)
        if name not in self.world.sensor_nodes:
            raise SnorkelError(
                f"node: expected one of {', '.join(self.world.sensor_nodes)}, got {name!r} "
                "(thruster boards run inside the world: their speed loop is part of the plant step)"
            )
        self.name = name
        self.node = self.world.sensor_nodes[name]

    def play(self, events) -> list:
        w, node, frames = self.world, self.node, []
        for ev in events:
            tag = ev[0]
            if tag == "s":
                tr = ev[3]
                w.state = w.state._replace(u=tr[0], v=tr[1], w=tr[2], r=tr[3], depth=tr[4], psi=tr[5])
                frames += node.sample(ev[1], ev[2])
            elif tag == "h":
                frames += node.heartbeat(ev[1])
            elif tag == "f":
                node.faults.apply(ev[1], ev[2])
            elif tag == "c":
                undo(node.faults, ev[1])
        return frames


class ExternalNodes:
    """World side of the bench channel (see the module docstring)."""

    def __init__(self, names, bench_port: int, clock: str, timeout_s: float, rt_wait_s: float = 0.02):
        self.names = tuple(names)
        self.clock, self.timeout_s, self.rt_wait_s = clock, timeout_s, rt_wait_s
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", int(bench_port)))
        self.addr: dict[str, tuple] = {}
        self.frames = dict.fromkeys(self.names, 0)
        self.missed = dict.fromkeys(self.names, 0)
        self.events: list[str] = []

    def _recv(self, timeout: float):
        self.sock.settimeout(max(timeout, 1e-4))
        try:
            data, addr = self.sock.recvfrom(65536)
        except TimeoutError:
            return None, None
        try:
            return json.loads(data), addr
        except ValueError:
            return None, None

    def attach(self, world, hello_timeout_s: float = 10.0) -> None:
        """Mark the boards external in `world` and wait for every node's HELLO."""
        world.set_external(self.names)
        deadline = time.monotonic() + hello_timeout_s
        while len(self.addr) < len(self.names):
            left = deadline - time.monotonic()
            if left <= 0:
                missing = [n for n in self.names if n not in self.addr]
                raise LockstepTimeout(
                    f"no HELLO from external node(s) {', '.join(missing)} within "
                    f"{hello_timeout_s:.1f} s: is `snorkel-hil node NAME --bench-port "
                    f"{self.sock.getsockname()[1]}` running?"
                )
            msg, addr = self._recv(min(left, 0.1))
            if msg and msg.get("hello") in self.names:
                self.addr[msg["hello"]] = addr
                self.sock.sendto(b'{"welcome": true}', addr)

    def exchange(self, k: int, world) -> int:
        """Send step k's events to every node, wait for their DONE(k, n); returns the frames they sent."""
        ev = world.take_external_events()
        for n in self.names:
            self.sock.sendto(json.dumps({"k": k, "ev": ev[n]}).encode(), self.addr[n])
        pending = set(self.names)
        total = 0
        wait = self.timeout_s if self.clock == "lockstep" else self.rt_wait_s
        deadline = time.monotonic() + wait
        while pending:
            left = deadline - time.monotonic()
            if left <= 0:
                if self.clock == "lockstep":
                    raise LockstepTimeout(
                        f"lockstep: step {k}: no DONE from external node(s) "
                        f"{', '.join(sorted(pending))} within {self.timeout_s:.1f} s "
                        "(node process stopped or killed)"
                    )
                for n in pending:
                    if not self.missed[n]:
                        self.events.append(
                            f"external node {n}: no DONE for step {k} within "
                            f"{self.rt_wait_s * 1e3:.0f} ms (counted 0; reported once)"
                        )
                    self.missed[n] += 1
                break
            msg, addr = self._recv(left)
            if not msg or msg.get("k") != k:
                continue
            name = next((n for n, a in self.addr.items() if a == addr), None)
            if name in pending:
                pending.discard(name)
                total += int(msg.get("n", 0))
                self.frames[name] += int(msg.get("n", 0))
        return total

    def close(self) -> None:
        for a in self.addr.values():
            try:
                self.sock.sendto(b'{"end": true}', a)
            except OSError:
                pass
        self.sock.close()

    def stats(self) -> dict:
        return {
            "nodes": list(self.names),
            "frames": dict(self.frames),
            "missed_steps": dict(self.missed),
            "events": list(self.events),
        }


def run_node(bench, port, name: str, bench_port: int, stop=lambda: False, silent_s: float = 30.0) -> dict:
    """The node process's loop: HELLO, then play every STEP and answer DONE, until END (returns stats)."""
    replica = NodeReplica(bench, port.codec, name)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.connect(("127.0.0.1", int(bench_port)))
    hello = json.dumps({"hello": name}).encode()
    steps = frames_sent = 0
    last_msg = time.monotonic()
    last_hello = 0.0
    welcomed = False
    try:
        while not stop():
            now = time.monotonic()
            if not welcomed and now - last_hello > 0.2:
                try:
                    sock.send(hello)
                except OSError:  # the world's socket is not bound yet (ECONNREFUSED)
                    pass
                last_hello = now
            if now - last_msg > silent_s:
                raise SnorkelError(
                    f"node {name}: nothing from the world for {silent_s:.0f} s on bench port {bench_port}"
                )
            sock.settimeout(0.1 if not welcomed else 0.5)
            try:
                data = sock.recv(1 << 20)
            except (TimeoutError, ConnectionRefusedError):
                continue
            last_msg = time.monotonic()
            msg = json.loads(data)
            if msg.get("welcome"):
                welcomed = True
                continue
            if msg.get("end"):
                break
            welcomed = True
            out = replica.play(msg["ev"])
            for m, sig in out:
                port.send(m, sig)
            frames_sent += len(out)
            steps += 1
            sock.send(json.dumps({"k": msg["k"], "n": len(out)}).encode())
    finally:
        sock.close()
    return {"node": name, "steps": steps, "frames": frames_sent, "sent": port.sent}
