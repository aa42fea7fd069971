"""Domain exceptions shared by every subpackage.

Each subclasses a built-in so callers may catch the built-in too (python-control's
``ControlDimension(ValueError)`` pattern). The command line turns a :class:`FlightIdError`
into one line on standard error and exit status 2.
"""


class FlightIdError(Exception):
    """Base of every error flightid reports to a user as one line."""


class InputError(FlightIdError, ValueError):
    """Bad user input: a file, key, option or array that is not what was expected.

    The message names what was wrong, where (file, line, key or argument) and what was
    expected.
    """


class TrimError(FlightIdError, RuntimeError):
    """JSBSim could not trim the aircraft at the requested flight condition."""


class EstimatorError(FlightIdError, ArithmeticError):
    """An estimator met a numerical failure it will not hide (e.g. a singular innovation
    covariance, which means lost excitation or bad input)."""
