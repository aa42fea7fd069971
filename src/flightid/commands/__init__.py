"""Subcommands of the ``flightid`` command line, one module each."""
