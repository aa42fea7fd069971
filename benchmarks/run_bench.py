"""Run flightid's benchmarks: the tables of ``flightid bench`` (its options too, e.g. ``--quick``)."""

import sys

from flightid.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
