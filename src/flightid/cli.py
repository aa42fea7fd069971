"""The ``flightid`` command line: a thin layer over the library.

Each subcommand lives in its own module exposing ``add_parsers(subparsers)`` which registers
the parser and sets ``func`` to a callable taking the parsed arguments and returning an exit
status. A :class:`flightid.errors.FlightIdError` becomes one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# Modules that each add one subcommand, in the order ``flightid --help`` lists them.
COMMAND_MODULES = [
    "flightid.testbed.commands.linearize",
    "flightid.testbed.commands.fly",
    "flightid.testbed.commands.identify",
    "flightid.testbed.commands.study",
    "flightid.testbed.commands.campaign",
    "flightid.testbed.commands.bench",
    "flightid.testbed.commands.faults",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="flightid",
        description="On-line minimum-variance identification and adaptive flight control on JSBSim.",
    )
    from flightid import __version__

    parser.add_argument("--version", action="version", version=f"flightid {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_parsers(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    from flightid.errors import FlightIdError

    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except FlightIdError as error:
        print(f"flightid {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"flightid {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
