"""Argument checks shared by every package (messages in the nfoursid style of DESIGN.md)."""

from __future__ import annotations

import numpy as np

from flightid.errors import InputError

__all__ = ["as_array", "check_shape", "frozen", "read_only"]


def as_array(value, name: str, shape: tuple, *, finite: bool = False) -> np.ndarray:
    """Return ``value`` as a float array of exactly ``shape``, or raise :class:`InputError`.

    ``Dimensions of `P0` (3, 4) are inconsistent. Expected (12, 12).``

    Parameters
    ----------
    value : array_like
        The argument to check; a float64 array is returned as it is (no copy).
    name : str
        The argument's name, quoted in the message.
    shape : tuple of int or str
        The expected shape; a str entry (e.g. ``"m"``) matches any length.
    finite : bool
        Also require every entry to be finite.
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"`{name}` is not a numeric array: {exc}.") from None
    if array.shape != shape:
        check_shape(array, name, shape)
    if finite and not np.isfinite(array).all():
        raise InputError(f"`{name}` has non-finite entries; expected finite values.")
    return array


def check_shape(array: np.ndarray, name: str, shape: tuple) -> None:
    """Raise :class:`InputError` naming ``name``, its shape and ``shape`` when they differ
    (a str entry of ``shape`` matches any length)."""
    matches = array.ndim == len(shape) and all(
        isinstance(want, str) or got == want for got, want in zip(array.shape, shape, strict=True))
    if not matches:
        expected = "(" + ", ".join(str(want) for want in shape) + ("," if len(shape) == 1 else "") + ")"
        raise InputError(f"Dimensions of `{name}` {tuple(array.shape)} are inconsistent. Expected {expected}.")


def frozen(array, dtype=float) -> np.ndarray:
    """Return a read-only copy of ``array``, so values held by frozen dataclasses stay values."""
    array = np.array(array, dtype=dtype)
    array.setflags(write=False)
    return array


def read_only(array: np.ndarray) -> np.ndarray:
    """Mark a freshly computed array read-only in place (no copy) and return it."""
    array.flags.writeable = False
    return array
