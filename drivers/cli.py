"""`snorkel-hil`: a thin dispatcher over the commands that each package contributes.

The dispatcher names no package.  Commands are found through entry points (as python-can
finds its bus interfaces): group ``snorkel_hil.commands``, name = the subcommand, value = a
module exposing ``add_arguments(parser)`` and ``run(args) -> int``.  hil registers its commands
(run, world, vehicle, bench, ...) and station its own (station, review, record) in pyproject.toml,
so hil and station never import each other to be reachable from one command (docs/architecture.md).
A command module is imported only when it runs (or for the top-level ``--help`` listing), so
`snorkel-hil paper` does not pay for Zenoh, Textual or Rerun.  Group ``snorkel_hil.startup``
holds hooks ``hook(command, argv)`` called before the command's module is imported (hil's: enter
the private network namespace of a udp bus before anything heavy is loaded).

Catch-all error handling lives here only: one line on stderr, the traceback only with --debug.
Exit codes, the same for every command (README, "Exit codes"):

- 0: success;
- 1: runtime error: the command ran and failed (a bus, link or file it could not
  open or write, a damaged log, a lockstep timeout, an internal error); also, without a
  message, when the reader of its stdout went away (`snorkel-hil log info LOG | head -1`), as
  Unix tools end on a closed pipe;
- 2: usage error: the command line is wrong (unknown command or option, an option
  value of the wrong type or range, a scenario/controller/plant name that does not
  resolve); argparse's own errors exit 2 too;
- 130: interrupted with Ctrl-C (SIGTERM is a clean stop: 0).
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import select
import signal
import sys
from collections.abc import Sequence
from importlib import metadata
from types import ModuleType

from drivers.errors import SnorkelError, UsageError
from drivers.startup import loading

EXIT_OK, EXIT_RUNTIME, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
COMMAND_GROUP = "snorkel_hil.commands"
STARTUP_GROUP = "snorkel_hil.startup"
DESCRIPTION = "the Snorkel HIL bench and surface station: one command, subcommands contributed by each package"


def commands() -> dict[str, metadata.EntryPoint]:
    """Every registered subcommand, by name (a name registered twice is an installation error)."""
    out: dict[str, metadata.EntryPoint] = {}
    for ep in metadata.entry_points(group=COMMAND_GROUP):
        if ep.name in out and out[ep.name].value != ep.value:
            raise SnorkelError(f"command {ep.name!r} is registered twice: {out[ep.name].value} and {ep.value}")
        out[ep.name] = ep
    return out


def _load(ep: metadata.EntryPoint) -> ModuleType:
    return importlib.import_module(ep.value.partition(":")[0])


def summary(module: ModuleType) -> str:
    """A command's one-line help: the first line of its docstring, without a leading "`usage`: "."""
    lines = (module.__doc__ or "").strip().splitlines()
    first = lines[0] if lines else ""
    return first.split("`: ", 1)[1] if first.startswith("`") and "`: " in first else first


def build_parser(found: dict[str, metadata.EntryPoint]) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="snorkel-hil", description=DESCRIPTION)
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in sorted(found):
        sub.add_parser(name, help=summary(_load(found[name])))
    return parser


def reject_non_finite(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Safety net for any float option not typed with drivers.cli_args.number: NaN or +-inf is a
    usage error naming the option, before the command runs (nothing applied)."""
    for action in parser._actions:  # noqa: SLF001 - argparse has no public list of actions
        value = getattr(args, action.dest, None)
        for v in value if isinstance(value, list) else [value]:
            if isinstance(v, float) and not math.isfinite(v):
                name = "/".join(action.option_strings) or action.dest
                raise UsageError(f"argument {name}: expected a finite number, but got {v!r}")


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    found = commands()
    debug = "--debug" in argv
    cmd = next((a for a in argv if a in found), None)  # find the command first: only its module is imported
    if cmd is None:
        build_parser(found).print_help()
        return EXIT_OK if not argv or argv[0] in ("-h", "--help") else EXIT_USAGE
    with loading():  # the command's imports, with the cyclic collector paused (drivers/startup.py)
        for hook in metadata.entry_points(group=STARTUP_GROUP):
            hook.load()(cmd, argv)
        module = _load(found[cmd])
    sub = argparse.ArgumentParser(prog=f"snorkel-hil {cmd}", description=summary(module))
    sub.add_argument("--debug", action="store_true", help="show tracebacks")
    module.add_arguments(sub)
    i = argv.index(cmd)
    try:
        args = sub.parse_args(argv[:i] + argv[i + 1 :])
    except SystemExit as stop:  # argparse: --help (0) or a usage error (2, message already printed)
        return EXIT_USAGE if stop.code else EXIT_OK
    args.debug = args.debug or debug
    terminated = []

    def _term(*_a: object) -> None:  # SIGTERM ends like Ctrl-C, so every `finally` stops what it started
        terminated.append(True)
        raise KeyboardInterrupt

    if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        signal.signal(signal.SIGTERM, _term)
    try:
        reject_non_finite(sub, args)  # NaN / inf in any float option: usage error, nothing run
        code = int(module.run(args) or EXIT_OK)
        sys.stdout.flush()  # here, so that a closed pipe is met below and not at the interpreter's exit
        return code
    except KeyboardInterrupt:
        return EXIT_OK if terminated else EXIT_INTERRUPTED  # asked to stop (SIGTERM): a clean end
    except Exception as err:  # process edge: one line, non-zero exit
        if isinstance(err, BrokenPipeError) and _stdout_reader_gone():
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # nothing more to flush at exit
            return EXIT_RUNTIME
        if args.debug:
            raise
        if isinstance(err, UsageError):
            print(f"{sub.format_usage().rstrip()}\nsnorkel-hil {cmd}: error: {err}", file=sys.stderr)
            return EXIT_USAGE
        kind = "error" if isinstance(err, SnorkelError) else f"internal error ({type(err).__name__})"
        print(f"snorkel-hil {cmd}: {kind}: {err}", file=sys.stderr)
        return EXIT_RUNTIME


def _stdout_reader_gone() -> bool:
    """stdout is a pipe whose reading end was closed (POLLERR on the writing end): the broken pipe was
    the output's, not a socket's or a child's inside the command."""
    try:
        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        return any(events & select.POLLERR for _, events in poller.poll(0))
    except (OSError, ValueError):
        return False


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
