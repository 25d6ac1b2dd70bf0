"""`snorkel-hil vehicle SCENARIO`: the controller process; knows only what arrives on CAN."""

from hil.commands.procs import (
    add_arguments,  # noqa: F401
    run_side,
)


def run(args) -> int:
    return run_side(args, "vehicle")
