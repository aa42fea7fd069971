"""Shape checks shared by the control modules (messages in the nfoursid style of DESIGN.md)."""

import numpy as np

from flightid.errors import InputError


def as_array(value, *, name, shape, finite=True):
    """Return ``value`` as a float array of exactly ``shape``, or raise :class:`InputError`.

    Parameters
    ----------
    value : array_like
        The argument to check.
    name : str
        The argument's name, quoted in the message.
    shape : tuple of int or str
        The expected shape; a str entry (e.g. ``"m"``) matches any length.
    finite : bool
        Also require every entry to be finite.
    """
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"`{name}` is not a numeric array: {exc}.") from None
    matches = array.ndim == len(shape) and all(
        isinstance(want, str) or got == want for got, want in zip(array.shape, shape)
    )
    if not matches:
        expected = "(" + ", ".join(str(want) for want in shape) + ("," if len(shape) == 1 else "") + ")"
        raise InputError(f"Dimensions of `{name}` {array.shape} are inconsistent. Expected {expected}.")
    if finite and not np.all(np.isfinite(array)):
        raise InputError(f"`{name}` has non-finite entries.")
    return array


def frozen(array, dtype=float):
    """Return a read-only copy of ``array``, so values held by frozen dataclasses stay values."""
    array = np.array(array, dtype=dtype)
    array.setflags(write=False)
    return array
