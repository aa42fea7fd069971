"""The error the controller reports when it cannot design a gain it would trust."""

from flightid.errors import FlightIdError


class ControlError(FlightIdError, ArithmeticError):
    """A controller design failed numerically and will not be hidden.

    Raised when a pair (A, B) is not stabilisable, the discrete algebraic Riccati equation
    has no stabilising solution, ``B^T B`` is too ill-conditioned to solve the feedforward of
    docs/method.md section 8, or the resulting closed loop ``A - B K`` is not stable, and there are no
    earlier gains to fall back on.
    """
