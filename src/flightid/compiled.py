"""Optional compilation of small numeric kernels with numba, and the small dense helpers they share.

A function passed to :func:`jit` is compiled (``numba.njit(cache=True)``) when numba imports and
runs as plain Python on numpy otherwise, so each kernel is written once and the package keeps
working without numba. Kernels are written in the subset numba compiles: arrays, loops, numpy
calls, no Python objects. For the 4 x 4 matrices of the closed loop, :func:`product` and
:func:`solve_in_place` as loops beat numba's BLAS and LAPACK paths, which also compile slowly.
"""

from __future__ import annotations

import numpy as np

try:
    import numba
except ImportError:  # pragma: no cover - numba is a dependency; the numpy path remains
    numba = None

#: True when numba is importable and :func:`jit` compiles.
AVAILABLE = numba is not None


def jit(function):
    """``function`` compiled by numba when it is available, else ``function`` itself."""
    return numba.njit(cache=True)(function) if AVAILABLE else function


@jit
def product(a, b):
    """a @ b as loops (small matrices; numba's BLAS path compiles slowly and calls slowly here)."""
    out = np.zeros((a.shape[0], b.shape[1]))
    for i in range(a.shape[0]):
        for l in range(a.shape[1]):
            for j in range(b.shape[1]):
                out[i, j] += a[i, l] * b[l, j]
    return out


@jit
def solve_in_place(W, rhs):
    """rhs <- W^-1 rhs by Gaussian elimination with partial pivoting (W is overwritten);
    False when W is singular."""
    n, width = W.shape[0], rhs.shape[1]
    for column in range(n):
        pivot = column
        for i in range(column + 1, n):
            if abs(W[i, column]) > abs(W[pivot, column]):
                pivot = i
        if not abs(W[pivot, column]) > 0.0:
            return False
        if pivot != column:
            for j in range(n):
                W[column, j], W[pivot, j] = W[pivot, j], W[column, j]
            for j in range(width):
                rhs[column, j], rhs[pivot, j] = rhs[pivot, j], rhs[column, j]
        for i in range(column + 1, n):
            factor = W[i, column] / W[column, column]
            for j in range(column, n):
                W[i, j] -= factor * W[column, j]
            for j in range(width):
                rhs[i, j] -= factor * rhs[column, j]
    for i in range(n - 1, -1, -1):
        for j in range(width):
            total = rhs[i, j]
            for l in range(i + 1, n):
                total -= W[i, l] * rhs[l, j]
            rhs[i, j] = total / W[i, i]
    return True
