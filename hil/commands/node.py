"""`snorkel-hil node NAME SCENARIO`: one emulated sensor board in a process of its own.

Its own CAN identity (it sends only NAME's ids), sensor model, noise, heartbeat and fault state; the
world (`snorkel-hil world --external-nodes NAME --bench-port P`) tells it over the bench-only channel
127.0.0.1:P when to sample which plant truth and when faults start and end
(hil/transport/external_nodes.py, docs/can.md "Nodes in processes of their own").
"""

from __future__ import annotations

import argparse
import json

from hil.commands.common import port_arg


def add_arguments(p: argparse.ArgumentParser) -> None:
    from hil.commands.common import add_run_arguments

    p.add_argument("name", metavar="NAME", help="gyro | hmr3000 | pressure | dvl")
    add_run_arguments(p)
    p.add_argument("--bus", choices=("auto", "vcan", "udp", "socketcan"), default="auto")
    p.add_argument("--channel", default=None, help="vcan0 / can0, or the udp multicast group")
    p.add_argument("--port", type=port_arg, default=None, help="udp port unique to the run")
    p.add_argument("--allow-lan", action="store_true", help="allow a udp bus outside a private namespace")
    p.add_argument(
        "--bench-port",
        type=port_arg,
        required=True,
        metavar="PORT",
        help="the world's --bench-port (127.0.0.1 UDP, bench-only)",
    )
    p.add_argument("--stats", default=None, metavar="JSON", help="write counters here at exit")


def run(args: argparse.Namespace) -> int:
    from hil.commands.common import load_bench
    from hil.commands.procs import _Stop, open_port
    from hil.transport.external_nodes import run_node

    stop = _Stop()
    bench = load_bench(args)
    port, handle = open_port(args, args.name)
    try:
        # this board never reads the bus: keep the kernel from queueing every frame of the run for it
        sock = getattr(getattr(handle.bus, "_multicast", None), "_socket", None)
        if sock is not None:
            import socket

            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        stats = run_node(bench, port, args.name, args.bench_port, stop)
        stats["transport"] = handle.transport
        stats["bus"] = handle.stats()
    finally:
        handle.shutdown()
    if args.stats:
        with open(args.stats, "w") as f:
            json.dump(stats, f)
    return 0
