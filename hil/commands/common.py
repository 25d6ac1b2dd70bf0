"""Arguments shared by run / paper / bench (issue 2 CLI conventions)."""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from drivers.cli_args import integer, number  # noqa: F401 - the bounded argparse types, re-exported
from hil.errors import ConfigError, UsageError


def seed_arg(text: str) -> int:
    """argparse type of ``--seed``: an integer >= 0 (numpy's SeedSequence takes no negative seed)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, but got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, but got {text!r}")
    return value


#: A UDP/TCP port given on the command line (0 is "any free port" where a command allows it).
port_arg = integer(1, 65535)
#: Rates in Hz (telemetry, redraw): positive and at most 1 kHz.
rate_hz_arg = number(0.0, 1000.0, lo_open=True)
#: A control period in s, the range controllers.toml allows (control_period_s).
control_period_arg = number(0.005, 1.0)
#: Worker processes of an embedded Dask cluster (0: in this process).
workers_arg = integer(0, 256)


@contextmanager
def command_line_names() -> Iterator[None]:
    """While resolving what the command line names (scenario, controller, plant): a ConfigError
    is a usage error (exit 2), with the same message."""
    try:
        yield
    except ConfigError as err:
        raise UsageError(str(err)) from err


def load_bench(args: argparse.Namespace) -> Any:
    """The Bench for ``args.scenario``, ``--controller``, ``--plant`` and ``--seed``; a name that
    does not resolve (or a file it names that does not load) is a usage error."""
    from hil.runner import Bench

    with command_line_names():
        return Bench.load(args.scenario, args.controller, args.plant, args.seed)


def add_run_arguments(p: argparse.ArgumentParser, scenario: bool = True) -> None:
    if scenario:
        p.add_argument("scenario", metavar="SCENARIO", help="name in configs/scenarios/ or a .toml path")
    p.add_argument("--controller", default=None, help="'afsm' for all DOFs, or e.g. 'yaw=afsm,heave=pi' (others PI)")
    p.add_argument(
        "--plant", default=None, metavar="FILE", help="truth profile name or .toml (default: the scenario's)"
    )
    p.add_argument("--seed", type=seed_arg, default=None, help="random seed, an integer >= 0")
    p.add_argument("--json", action="store_true", help="print JSON (SI units)")
    p.add_argument("--measured", action="store_true", help="metrics against the sensor signals, as the paper had to")


def metrics_table(result: dict) -> str:
    keys = (
        "position_error",
        "velocity_error",
        "effort",
        "saturated_fraction",
        "position_error_rms",
        "velocity_error_rms",
    )
    lines = [
        f"{result['scenario']}  controller={result['controller']}  transport={result['transport']}  "
        f"seed={result['seed']}  sim={result['sim_s']:.0f}s  wall={result['wall_s']:.2f}s",
        f"{'dof':<6}" + "".join(f"{k:>20}" for k in keys),
    ]
    if not result["dofs"]:
        return lines[0] + f"\nno error norms: {result['no_metrics']}"
    for dof, m in result["dofs"].items():
        lines.append(f"{dof:<6}" + "".join(f"{m[k]:>20.5f}" for k in keys))
    return "\n".join(lines)
