"""`snorkel-hil` command line: a thin shell that dispatches to subcommand modules.

Each subcommand lives in its own module exposing ``add_arguments(parser)`` and
``run(args) -> int``; they are imported lazily so that `snorkel-hil paper`
does not pay for Zenoh, Textual or Rerun.  Catch-all error handling lives here
only (style.md #7: one line on stderr, the traceback only with --debug), with one
exit-code convention for every command (README, "Exit codes"):

- 0: success;
- 1: runtime error: the command ran and failed (a bus, link or file it could not
  open or write, a damaged log, a lockstep timeout, an internal error);
- 2: usage error: the command line is wrong (unknown command or option, an option
  value of the wrong type or range, a scenario/controller/plant name that does not
  resolve); argparse's own errors exit 2 too;
- 130: interrupted with Ctrl-C (SIGTERM is a clean stop: 0).
"""
from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

EXIT_OK, EXIT_RUNTIME, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130

# name -> (module, one-line help).  Add one line per subcommand.
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("hil.commands.run", "run one scenario and print its metrics"),
    "paper": ("hil.commands.paper", "reproduce the paper's Section 5 (five experiments x four controllers)"),
    "campaign": ("hil.commands.campaign", "many runs as one test plan on Dask: results.parquet, junit.xml, report"),
    "perf": ("hil.commands.perf", "benchmarks (suites: core, can, link, tui, log)"),
    "tether": ("hil.commands.tether", "tether emulator between station and vehicle (latency, loss, cuts)"),
    "candump": ("hil.commands.candump", "print the frames on the CAN bus (decoded with the DBC on --decode)"),
    "log": ("hil.commands.log", "inspect, check, recover, merge and export MCAP run logs"),
    "station": ("hil.commands.station", "operator TUI over the Zenoh link (Textual)"),
    "review": ("hil.commands.review", "turn an MCAP run log into a Rerun recording (viewer or .rrd)"),
    "bench": ("hil.commands.bench", "the whole bench: world, vehicle, tether and station (or --headless)"),
    "world": ("hil.commands.world", "the world process: plant + emulated HCS12 nodes on the CAN bus"),
    "vehicle": ("hil.commands.vehicle", "the vehicle process: controllers, knowing only what arrives on CAN"),
    "node": ("hil.commands.node", "one emulated sensor board in a process of its own (world --external-nodes)"),
    "sil": ("hil.commands.sil", "the vehicle software in the loop: the world in its process, no CAN bus"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="snorkel-hil", description=__doc__.splitlines()[0])
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_) in COMMANDS.items():
        p = sub.add_parser(name, help=help_)
        p.set_defaults(_module=module)
        # Arguments are added lazily only for the chosen command (see main).
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    # Find the command first so only its module is imported.
    debug = "--debug" in argv
    cmd = next((a for a in argv if a in COMMANDS), None)
    if cmd is None:
        parser.print_help()
        return EXIT_OK if not argv or argv[0] in ("-h", "--help") else EXIT_USAGE
    from hil.commands.early_netns import maybe_reexec

    maybe_reexec(cmd, argv)  # udp bus: into the private namespace before importing anything heavy
    module = importlib.import_module(COMMANDS[cmd][0])
    sub = argparse.ArgumentParser(prog=f"snorkel-hil {cmd}", description=COMMANDS[cmd][1])
    sub.add_argument("--debug", action="store_true", help="show tracebacks")
    module.add_arguments(sub)
    i = argv.index(cmd)
    try:
        args = sub.parse_args(argv[:i] + argv[i + 1 :])
    except SystemExit as stop:  # argparse: --help (0) or a usage error (2, message already printed)
        return EXIT_USAGE if stop.code else EXIT_OK
    args.debug = args.debug or debug
    import signal

    terminated = []

    def _term(*_a):  # SIGTERM ends like Ctrl-C, so every `finally` stops what it started
        terminated.append(True)
        raise KeyboardInterrupt
    if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        signal.signal(signal.SIGTERM, _term)
    try:
        from hil.commands.common import reject_non_finite

        reject_non_finite(sub, args)  # NaN / inf in any float option: usage error, nothing run
        return int(module.run(args) or EXIT_OK)
    except KeyboardInterrupt:
        return EXIT_OK if terminated else EXIT_INTERRUPTED  # asked to stop (SIGTERM): a clean end
    except Exception as err:  # process edge: one line, non-zero exit
        if args.debug:
            raise
        from hil.errors import SnorkelError, UsageError

        if isinstance(err, UsageError):
            print(f"{sub.format_usage().rstrip()}\nsnorkel-hil {cmd}: error: {err}", file=sys.stderr)
            return EXIT_USAGE
        kind = "error" if isinstance(err, SnorkelError) else f"internal error ({type(err).__name__})"
        print(f"snorkel-hil {cmd}: {kind}: {err}", file=sys.stderr)
        return EXIT_RUNTIME


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
