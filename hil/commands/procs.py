"""`snorkel-hil world` and `snorkel-hil vehicle`: the two sides of the CAN bus as OS processes."""

from __future__ import annotations

import argparse
import json
import signal
import sys

from hil.commands.common import add_run_arguments, control_period_arg, number, port_arg, rate_hz_arg


def add_process_arguments(p: argparse.ArgumentParser) -> None:
    add_run_arguments(p)
    p.add_argument("--bus", choices=("auto", "vcan", "udp", "socketcan"), default="auto")
    p.add_argument("--channel", default=None, help="vcan0 / can0, or the udp multicast group")
    p.add_argument("--port", type=port_arg, default=None, help="udp port unique to the run")
    p.add_argument("--clock", choices=("lockstep", "realtime"), default="lockstep")
    p.add_argument("--record", default=None, metavar="NPZ", help="write this side's per-step record here")
    p.add_argument("--stats", default=None, metavar="JSON", help="write counters here at exit")
    p.add_argument("--timeout", type=number(0.0, 3600.0, lo_open=True), default=5.0, help="lockstep timeout (s)")
    p.add_argument(
        "--allow-lan",
        action="store_true",
        help="allow a udp bus outside a private namespace, and (vehicle) a --link-listen "
        "on a wildcard or non-loopback address (README 'Network exposure')",
    )
    p.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="AT:NODE:KIND[:VALUE[:DURATION]]",
        help="world: inject a node fault (repeatable; added to the scenario's [[faults]])",
    )
    p.add_argument(
        "--health-json",
        default=None,
        metavar="PATH",
        help="vehicle: write node states and safe action of every step here at exit",
    )
    p.add_argument(
        "--external-nodes",
        default="",
        metavar="NODE,...",
        help="world: these sensor boards run as `snorkel-hil node NAME` (hil/transport/external_nodes.py)",
    )
    p.add_argument(
        "--bench-port",
        type=port_arg,
        default=None,
        metavar="PORT",
        help="world/node: 127.0.0.1 UDP port of the bench-only world<->node channel",
    )
    p.add_argument(
        "--control-period",
        type=control_period_arg,
        default=None,
        metavar="S",
        help="override controllers.toml control_period_s (give both sides the same), e.g. 0.02",
    )
    g = p.add_argument_group("Zenoh link (vehicle)")
    g.add_argument("--vehicle-id", default=None, help="publish telemetry under snorkel/<ID>/... (enables the link)")
    g.add_argument("--link-listen", default=None, metavar="ENDPOINT", help="e.g. tcp/127.0.0.1:7447")
    g.add_argument(
        "--station",
        action="store_true",
        help="a station takes part: start disarmed, failsafe on link loss (default: headless, armed)",
    )
    g.add_argument("--telemetry-hz", type=rate_hz_arg, default=10.0)
    g.add_argument("--failsafe-s", type=number(0.0, 60.0, lo_open=True), default=1.0)
    g.add_argument("--failsafe-action", choices=("hold_depth", "zero_thrust", "surface"), default="hold_depth")
    g.add_argument(
        "--secrets",
        default=None,
        metavar="DIR",
        help="bench secrets folder (drivers/link/security.py): vehicle: TLS + usrpwd + ACL on its "
        "--link-listen (tls/ endpoints); world: the world user on --fault-connect (tls/) and "
        "--link-connect",
    )
    g = p.add_argument_group("run log (issue 6, hil/run_log.py)")
    g.add_argument(
        "--link-connect",
        default=None,
        metavar="ENDPOINT",
        help="world: publish the truth on snorkel/<--vehicle-id>/truth to this bench-side endpoint "
        "(the station recorder's; never the vehicle's)",
    )
    g.add_argument(
        "--link-wait-s",
        type=number(0.0, 600.0),
        default=0.0,
        help="world: wait up to this long for the truth's subscriber before the first step",
    )
    g.add_argument(
        "--can-log",
        default=None,
        metavar="MCAP",
        help="vehicle: record every CAN frame sent and received (raw and decoded) to this MCAP",
    )
    g.add_argument(
        "--fault-connect",
        default=None,
        metavar="ENDPOINT",
        help="world: answer the vehicle's operator faults (snorkel/<--vehicle-id>/world/fault) "
        "over a bench-side session to this endpoint (the vehicle's --link-listen)",
    )


class _Stop:
    def __init__(self) -> None:
        self.flag = False
        for s in (signal.SIGTERM, signal.SIGINT):
            signal.signal(s, self._set)

    def _set(self, *_a) -> None:
        self.flag = True

    def __call__(self) -> bool:
        return self.flag


def open_port(args, node: str):
    from drivers import netns
    from drivers.bus import BusHandle, resolve_kind
    from drivers.can_codec import CanCodec
    from hil.transport.frames import FramePort

    codec = CanCodec()
    kind = resolve_kind(args.bus, args.channel)
    if kind == "udp" and not args.allow_lan:
        netns.enter_private_netns_or_reexec(sys.argv[1:])
    own = (
        codec.frame_ids_sent_by(node)
        if node != "world"
        else frozenset().union(*(codec.frame_ids_sent_by(n) for n in codec.node_names() if n != "vehicle"))
    )
    handle = BusHandle(kind, args.channel, args.port, own_ids=own, allow_lan=args.allow_lan)
    return FramePort(handle, codec), handle


def run_side(args, side: str) -> int:
    from hil.commands.common import load_bench
    from hil.record import RunRecord

    stop = _Stop()
    bench = load_bench(args)
    if getattr(args, "control_period", None):
        bench.ctrl = type(bench.ctrl).model_validate(
            {**bench.ctrl.model_dump(by_alias=True), "control_period_s": args.control_period}
        )
    if args.fault:
        from hil.commands.common import command_line_names
        from hil.faults import parse_fault

        with command_line_names():  # a malformed --fault is a usage error
            extra = tuple(parse_fault(f) for f in args.fault)
        bench.scenario = bench.scenario.model_copy(update={"faults": bench.scenario.faults + extra})
    health: list[dict] = []

    def on_step(k, out) -> None:
        health.append(
            {
                "k": k,
                "t": out.step.t_s,
                "states": out.node_states,
                "horizontal": out.safe.horizontal,
                "vertical": out.safe.vertical,
                "reason": out.safe.reason,
                "can": out.can_states,
                "setpoints_N": list(out.setpoints_N),
                "pos": out.step.positions,
                "vel": out.step.velocities,
            }
        )

    port, handle = open_port(args, "world" if side == "world" else "vehicle")
    try:
        if side == "world":
            from hil.transport.world_loop import run_world

            truth = externals = None
            world_sec = None
            if args.secrets:
                from drivers.link.security import ensure_bench_secrets

                world_sec = ensure_bench_secrets(args.secrets).world()
            if args.vehicle_id and args.link_connect:
                from hil.run_log import TruthLink

                truth = TruthLink(args.vehicle_id, args.link_connect, args.link_wait_s, security=world_sec)
            try:
                faults = None
                if args.vehicle_id and args.fault_connect:
                    from drivers.link.fault_relay import WorldFaultLink

                    faults = WorldFaultLink(args.vehicle_id, args.fault_connect, security=world_sec)
                if args.external_nodes:
                    from hil.errors import UsageError
                    from hil.transport.external_nodes import ExternalNodes

                    if not args.bench_port:
                        raise UsageError("--external-nodes needs --bench-port (the nodes' --bench-port)")
                    externals = ExternalNodes(args.external_nodes.split(","), args.bench_port, args.clock, args.timeout)
                on_world = None
                if faults is not None:
                    from hil.faults import apply_fault_command

                    fault_link = faults

                    def on_world(world) -> None:  # the world's loop takes each fault within 0.5 s
                        fault_link.attach(lambda m: apply_fault_command(world, m, wait_s=0.5))

                record, stats = run_world(
                    bench, port, args.clock, args.timeout, stop, on_truth=truth, on_world=on_world, externals=externals
                )
                if externals is not None:
                    stats["external_nodes"] = externals.stats()
            finally:
                if externals is not None:
                    externals.close()
                if truth is not None:
                    truth.close()
                if faults is not None:
                    faults.close()
            if faults is not None:
                stats["operator_faults"] = faults.counts()
            cols = record.truth_cols
        else:
            from hil.transport.vehicle_loop import run_vehicle

            tap = None
            if args.can_log:
                from hil.run_log import CanTap

                tap = CanTap(
                    handle, port.codec, args.can_log, args.vehicle_id or "vehicle", args.channel or handle.transport
                )
            link = None
            if args.vehicle_id:
                from hil.vehicle_link import VehicleLink, bench_config

                security = None
                if args.secrets:
                    from drivers.link.security import ensure_bench_secrets

                    security = ensure_bench_secrets(args.secrets).for_role("vehicle")
                from hil.commands.common import command_line_names

                with command_line_names():  # a --link-listen refused (wildcard, LAN, malformed): usage
                    link = VehicleLink(
                        args.vehicle_id,
                        args.link_listen or "tcp/127.0.0.1:7447",
                        args.station,
                        args.telemetry_hz,
                        bench.ctrl.control_period_s,
                        args.failsafe_s,
                        security=security,
                        scenario=bench.scenario.name,
                        failsafe_action=args.failsafe_action,
                        config=bench_config(bench),
                        allow_lan=args.allow_lan,
                    )
                link.port, link.transport = port, handle.transport
            try:
                record, stats = run_vehicle(
                    bench,
                    port,
                    args.clock,
                    bench.n_steps,
                    stop=stop,
                    link=link,
                    on_step=on_step if args.health_json else None,
                    input_record=tap.input_recorder() if tap is not None else None,
                )
            finally:
                if link is not None:
                    stats_events = link.events
                    link.close()
                if tap is not None:
                    tap.close()
            if link is not None:
                stats["link_events"] = stats_events
                stats["telemetry_published"] = dict(link.pub.published)
            cols = record.control_cols
        stats["transport"] = handle.transport
        stats["bus"] = handle.stats()
    finally:
        handle.shutdown()
    if args.record:
        RunRecord.save_cols(args.record, cols)
    if args.stats:
        with open(args.stats, "w") as f:
            json.dump(stats, f)
    if args.health_json and side == "vehicle":
        with open(args.health_json, "w") as f:
            json.dump(health, f)
    return 0


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_process_arguments(p)
