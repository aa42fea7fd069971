"""The ``flightid`` command line: a thin layer over the library.

Each subcommand lives in its own module exposing ``add_parsers(subparsers)``, which registers the
parser and sets ``func`` to a callable taking the parsed arguments and returning an exit status.
A :class:`flightid.errors.FlightIdError` becomes one line on stderr and exit status 2; Ctrl-C
and SIGTERM stop at the next sample or run (:mod:`flightid.testbed.interruption`), exit 130 or
143. The command modules import the library only when they run, so this answers ``--help``
and argument errors at once.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from flightid import __version__
from flightid.commands import aircraft, bench, campaign, estimators, faults, fly, identify, linearize, study
from flightid.errors import FlightIdError
from flightid.testbed import interruption

#: Modules that each add subcommands, in the order ``flightid --help`` lists them.
COMMAND_MODULES = (linearize, aircraft, fly, identify, study, campaign, bench, faults, estimators)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="flightid",
        description="On-line minimum-variance identification and adaptive flight control on JSBSim.",
    )
    parser.add_argument("--version", action="version", version=f"flightid {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in COMMAND_MODULES:
        module.add_parsers(subparsers)
    for subparser in subparsers.choices.values():
        subparser.set_defaults(parser=subparser)
    return parser


#: Commands that fly or identify, and so run the compiled kernels.
FLYING = frozenset({"fly", "compare", "campaign", "study", "faults", "bench", "validate", "identify"})


def kernels_cached() -> bool:
    """Whether numba's on-disk cache holds compiled kernels of flightid: its index files beside the
    modules, under NUMBA_CACHE_DIR, or in the user's cache (where numba goes when the package's
    folder is read-only)."""
    places = [Path(os.environ["NUMBA_CACHE_DIR"])] if os.environ.get("NUMBA_CACHE_DIR") else [
        Path(__file__).parent, Path.home() / ".cache" / "numba"]
    return any(next(place.rglob("flightid*.nbi") if place.name == "numba" else place.rglob("*.nbi"), None)
               for place in places if place.is_dir())


def main(argv: list[str] | None = None) -> int:
    with interruption.handled():
        parser = build_parser()
        args, unknown = parser.parse_known_args(argv)
        if unknown:             # the subcommand's own usage, not the top level's
            getattr(args, "parser", parser).error(f"unrecognized arguments: {' '.join(unknown)}")
        if not getattr(args, "func", None):
            parser.print_help()
            return 2
        if args.command in FLYING and not kernels_cached():
            print("flightid: compiling its numerical kernels on first use (about 30 s; cached for every later run)",
                  file=sys.stderr, flush=True)
        try:
            status = int(args.func(args) or 0)
        except FlightIdError as error:
            print(f"flightid {args.command}: error: {error}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:       # a second Ctrl-C: stopped at once
            print(f"flightid {args.command}: interrupted", file=sys.stderr)
            return 130
        if interruption.requested():
            print(f"flightid {args.command}: interrupted; what was done is saved", file=sys.stderr)
            return interruption.exit_status()
        return status


if __name__ == "__main__":
    sys.exit(main())
