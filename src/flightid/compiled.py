"""Optional compilation of small numeric kernels with numba, and the small dense helpers they share.

A function passed to :func:`jit` is compiled (``numba.njit(cache=True)``) when numba imports and
runs as plain Python on numpy otherwise, so each kernel is written once and the package keeps
working without numba. Kernels are written in the subset numba compiles: arrays, loops, numpy
calls, no Python objects. For the 4 x 4 matrices of the closed loop, these helpers as loops
beat numba's BLAS and LAPACK paths and its array expressions, which also compile slowly.
"""

from __future__ import annotations

import math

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
    out = np.empty((a.shape[0], b.shape[1]))
    product_into(a, b, out)
    return out


@jit
def product_into(a, b, out):
    """out = a @ b, each entry summed over l in order from 0.0 (the figures of :func:`product`,
    without a new array; ``b`` may be a transposed view)."""
    for i in range(a.shape[0]):
        for j in range(b.shape[1]):
            total = 0.0
            for l in range(a.shape[1]):
                total += a[i, l] * b[l, j]
            out[i, j] = total


@jit
def plus(a, b, scale):
    """a + scale * b for matrices, as loops (numba's array expressions compile their broadcasting
    and its error messages, seconds per kernel on the first run)."""
    out = np.empty(a.shape)
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            out[i, j] = a[i, j] + scale * b[i, j]
    return out


@jit
def symmetric_sum_into(a, b, out):
    """out = the symmetric part of a + b, as ``symmetric_part(plus(a, b, 1.0))`` computes it,
    without new arrays."""
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            out[i, j] = 0.5 * ((a[i, j] + b[i, j]) + (a[j, i] + b[j, i]))


@jit
def carve(work, start, rows, cols):
    """(the rows x cols matrix of ``work`` from ``start`` on, the index after it): scratch matrices
    cut from one array, which costs less than an array each."""
    end = start + rows * cols
    return work[start:end].reshape((rows, cols)), end


@jit
def symmetric_part(M):
    """(M + M^T) / 2, as loops."""
    out = np.empty(M.shape)
    for i in range(M.shape[0]):
        for j in range(M.shape[1]):
            out[i, j] = 0.5 * (M[i, j] + M[j, i])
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


@jit
def cholesky_lower(S, n, L):
    """L with S = L L^T for a symmetric positive definite n x n S (its lower triangle read), into
    L's lower triangle; False if S is not SPD."""
    for i in range(n):
        for j in range(i + 1):
            total = S[i, j]
            for k in range(j):
                total -= L[i, k] * L[j, k]
            if i == j:
                if not total > 0.0:
                    return False
                L[i, i] = np.sqrt(total)
            else:
                L[i, j] = total / L[j, j]
    return True


@jit
def cholesky_inverse(S, n, L, Linv, out):
    """out = S^-1 for a symmetric positive definite n x n S (Cholesky, S = L L^T); False if not SPD."""
    if not cholesky_lower(S, n, L):
        return False
    # L^-1 (lower triangular), then S^-1 = L^-T L^-1.
    for i in range(n):
        Linv[i, i] = 1.0 / L[i, i]
        for j in range(i):
            total = 0.0
            for k in range(j, i):
                total -= L[i, k] * Linv[k, j]
            Linv[i, j] = total / L[i, i]
    for i in range(n):
        for j in range(i + 1):
            total = 0.0
            for k in range(i, n):
                total += Linv[k, i] * Linv[k, j]
            out[i, j] = total
            out[j, i] = total
    return True


@jit
def thin_svd(a):
    """(U, s, V) with ``a = U diag(s) V^T`` for a tall n x m ``a`` (n >= m), by one-sided Jacobi
    rotations of its columns (Hestenes): a few sweeps for the m = 2 inputs here. ``s`` is not
    sorted; a zero column gives a zero singular value and a zero column of U."""
    n, m = a.shape
    U, V = a.copy(), np.eye(m)
    for _ in range(60):
        rotated = False
        for p in range(m - 1):
            for q in range(p + 1, m):
                alpha = beta = gamma = 0.0
                for i in range(n):
                    alpha += U[i, p] * U[i, p]
                    beta += U[i, q] * U[i, q]
                    gamma += U[i, p] * U[i, q]
                if abs(gamma) <= 1e-15 * np.sqrt(alpha * beta) or gamma == 0.0:
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                c = 1.0 / np.sqrt(1.0 + t * t)
                s = c * t
                for i in range(n):
                    U[i, p], U[i, q] = c * U[i, p] - s * U[i, q], s * U[i, p] + c * U[i, q]
                for i in range(m):
                    V[i, p], V[i, q] = c * V[i, p] - s * V[i, q], s * V[i, p] + c * V[i, q]
        if not rotated:
            break
    singular_values = np.zeros(m)
    for j in range(m):
        norm = 0.0
        for i in range(n):
            norm += U[i, j] * U[i, j]
        singular_values[j] = np.sqrt(norm)
        if singular_values[j] > 0.0:
            for i in range(n):
                U[i, j] /= singular_values[j]
    return U, singular_values, V


@jit
def is_positive_definite(S):
    """True when the symmetric ``S`` (its lower triangle read) has a Cholesky factor."""
    n = S.shape[0]
    return cholesky_lower(S, n, np.empty((n, n)))     # (the factor alone: the check needs no inverse)


@jit
def affine(A, x, B, u):
    """``A x + B u`` for vectors x, u, as loops (every sample of the closed loop)."""
    out = np.empty(A.shape[0])
    affine_into(A, x, B, u, out)
    return out


@jit
def affine_into(A, x, B, u, out):
    """out = ``A x + B u``, as :func:`affine` computes it, without a new array."""
    for i in range(A.shape[0]):
        total = 0.0
        for j in range(A.shape[1]):
            total += A[i, j] * x[j]
        for j in range(B.shape[1]):
            total += B[i, j] * u[j]
        out[i] = total


@jit
def all_finite(first, second):
    """Every entry of both arrays finite (one compiled pass, no temporaries, no overflow)."""
    # Loops, not all() of a generator: numba compiles these, and a generator there is slow.
    for value in first.ravel():
        if not math.isfinite(value):
            return False
    for value in second.ravel():
        if not math.isfinite(value):
            return False
    return True


#: Relative convergence tolerance and iteration limit of :func:`solve_dare_doubling`.
DOUBLING_TOLERANCE = 1e-13
DOUBLING_MAX_ITERATIONS = 64


def solve_dare_doubling(A, B, Q, R, *, tolerance=DOUBLING_TOLERANCE, max_iterations=DOUBLING_MAX_ITERATIONS):
    """Stabilising solution X of the discrete algebraic Riccati equation, or None.

    ``X = A^T X A - A^T X B (R + B^T X B)^-1 B^T X A + Q``, by the structure-preserving doubling
    algorithm (Chu, Fan & Lin 2005), which converges quadratically for a stabilisable and
    detectable pair::

        W_k     = I + G_k H_k
        A_{k+1} = A_k W_k^-1 A_k
        G_{k+1} = G_k + A_k W_k^-1 G_k A_k^T
        H_{k+1} = H_k + A_k^T H_k W_k^-1 A_k          with A_0 = A, G_0 = B R^-1 B^T, H_0 = Q

    and H_k -> X. Returns None when it has not converged to ``tolerance`` (relative) within
    ``max_iterations`` doublings or a W_k is singular, so that the caller can fall back. The
    controller's design and the filter-error bound both solve theirs with it; compiled, it is an
    order of magnitude faster than the same iteration as numpy calls (and than SciPy's solver)
    for the 4 x 4 problems here.
    """
    arrays = (np.ascontiguousarray(M, dtype=float) for M in (A, B, Q, R))
    with np.errstate(over="ignore", invalid="ignore"):
        converged, X = riccati_doubling(*arrays, tolerance, max_iterations)
    return X if converged else None


@jit
def riccati_doubling(A, B, Q, R, tolerance, max_iterations):
    """(converged, H_k) of the doubling iteration of :func:`solve_dare_doubling`.

    Written as loops on preallocated n x n buffers with an in-place elimination
    (:func:`solve_in_place`): for the lateral 4 x 4 problem the cost of array
    expressions is their allocation and dispatch, not arithmetic, and numba compiles them
    slowly (seconds on the first run).
    """
    n = A.shape[0]
    R_inv_Bt = B.T.copy()                       # (a copy: solve_in_place overwrites it)
    if not solve_in_place(R.copy(), R_inv_Bt):
        return False, Q.copy()
    A_k, G_k, H_k = A.copy(), product(B, R_inv_Bt), Q.copy()       # G_0 = B R^-1 B^T
    W, solved = np.empty((n, n)), np.empty((n, 2 * n))
    H_W_A, W_G_At, H_next, row = np.empty((n, n)), np.empty((n, n)), np.empty((n, n)), np.empty(n)
    for _ in range(max_iterations):
        for i in range(n):                                 # W = I + G H,  [W^-1 A, W^-1 G]
            for j in range(n):
                total = 1.0 if i == j else 0.0
                for l in range(n):
                    total += G_k[i, l] * H_k[l, j]
                W[i, j] = total
                solved[i, j] = A_k[i, j]
                solved[i, n + j] = G_k[i, j]
        if not solve_in_place(W, solved):
            return False, H_k
        for i in range(n):                                 # H W^-1 A,  W^-1 G A^T
            for j in range(n):
                h = 0.0
                g = 0.0
                for l in range(n):
                    h += H_k[i, l] * solved[l, j]
                    g += solved[i, n + l] * A_k[j, l]
                H_W_A[i, j] = h
                W_G_At[i, j] = g
        change, largest, finite = 0.0, 1.0, True
        for i in range(n):                                 # H+ = H + A^T H W^-1 A
            for j in range(n):
                total = H_k[i, j]
                for l in range(n):
                    total += A_k[l, i] * H_W_A[l, j]
                H_next[i, j] = total
        for i in range(n):                                 # G+ = G + A W^-1 G A^T
            for j in range(n):
                total = G_k[i, j]
                for l in range(n):
                    total += A_k[i, l] * W_G_At[l, j]
                G_k[i, j] = total                          # (reads G_k[i, j] only: in place)
                finite = finite and math.isfinite(total)
        for i in range(n):                                 # A+ = A W^-1 A, row by row in place
            row[:] = 0.0
            for j in range(n):
                for l in range(n):
                    row[j] += A_k[i, l] * solved[l, j]
            for j in range(n):
                A_k[i, j] = row[j]
                finite = finite and math.isfinite(row[j])
        for i in range(n):
            for j in range(n):
                value = 0.5 * (H_next[i, j] + H_next[j, i])
                finite = finite and math.isfinite(value)
                change = max(change, abs(H_next[i, j] - H_k[i, j]))
                largest = max(largest, abs(H_next[i, j]))
        if not finite:
            return False, H_k
        for i in range(n):
            for j in range(n):
                H_k[i, j] = 0.5 * (H_next[i, j] + H_next[j, i])
        if change <= tolerance * largest:
            return True, H_k
    return False, H_k
