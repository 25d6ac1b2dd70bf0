"""`snorkel-hil world SCENARIO`: plant + all emulated HCS12 nodes on the CAN bus."""

from hil.commands.procs import (
    add_arguments,  # noqa: F401
    run_side,
)


def run(args) -> int:
    return run_side(args, "world")
