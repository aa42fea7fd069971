"""Optional compilation of small numeric kernels with numba.

A function passed to :func:`jit` is compiled (``numba.njit(cache=True)``) when numba imports and
runs as plain Python on numpy otherwise, so each kernel is written once and the package keeps
working without numba. Kernels are written in the subset numba compiles: arrays, loops, numpy
calls, no Python objects.
"""

from __future__ import annotations

try:
    import numba
except ImportError:  # pragma: no cover - numba is a dependency; the numpy path remains
    numba = None

#: True when numba is importable and :func:`jit` compiles.
AVAILABLE = numba is not None


def jit(function):
    """``function`` compiled by numba when it is available, else ``function`` itself."""
    return numba.njit(cache=True)(function) if AVAILABLE else function
