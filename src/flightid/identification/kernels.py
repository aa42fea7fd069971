"""Compiled kernel of the minimum-variance update (numba), for the default form of the filter.

The same equations as :meth:`MinimumVariance._step` for ``noise_model="exact"`` and
``second_moment="conditional"`` (with or without bias reduction, constant or random-walk
parameters), written as loops over the structure's index arrays so that numba compiles them:

    M       = P + Q                                                     (26)
    R_omega = R + Ah R Ah^T + E{C_eta M C_eta^T}                        (16), exact form
    S       = C M C^T + R_omega,   K = M C^T S^-1                       (14)
    q+      = q + K (z - C q) (+ P+ g)                                  (9), (21)
    P+      = (I - K C) M (I - K C)^T + K R_omega K^T                   (15), Joseph form

The regressor C has one non-zero per column (unknown k lives in row r_k, multiplying
phi[c_k]); the loops use that, which is where the speed comes from besides compilation. Tests
check the kernel against the numpy path to 1e-10. Without numba, flightid uses the numpy path.
"""

from __future__ import annotations

import numpy as np

try:
    import numba
except ImportError:  # pragma: no cover - numba is a dependency; the numpy path remains
    numba = None

AVAILABLE = numba is not None


def _cholesky_inverse(S, n, L, Linv, out):
    """out = S^-1 for a symmetric positive definite n x n S (Cholesky, S = L L^T); False if not SPD."""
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


def _workspace(p, n):
    """Scratch arrays of one update, allocated once per call of the batch kernel."""
    return (np.empty((p, p)), np.empty(p), np.empty(n), np.empty((n, n)), np.empty((n, n)), np.empty((p, n)),
            np.empty((n, n)), np.empty((n, n)), np.empty((n, n)), np.empty((n, n)), np.empty((p, n)),
            np.empty((n, p)), np.empty((p, p)), np.empty((p, n)), np.empty((p, n)), np.empty((n, n)), np.empty(p))


def _mv_step(q, P, phi, y_next, theta_known, rows, cols, n, noise_var, Q, use_Q, bias_reduction,
             q_out, P_out, nu_out, work):
    """One MV update into q_out, P_out, nu_out; returns (ok, nis). ok False: S or R_omega not SPD."""
    M, c, z, A, Rw, U, S, L, Linv, S_inv, K, CM, T, TC, KR, W, g = work
    p = q.shape[0]
    width = phi.shape[0]
    # M = P + Q  (26)
    for a in range(p):
        for b in range(p):
            M[a, b] = P[a, b] + Q[a, b] if use_Q else P[a, b]
    # c_k = phi[c_k], the only non-zero of column k of C (in row r_k).
    for k in range(p):
        c[k] = phi[cols[k]]
    # z = y(k+1) - D s: subtract the known part of Theta phi  (7)
    for i in range(n):
        total = y_next[i]
        for j in range(width):
            total -= theta_known[i, j] * phi[j]
        z[i] = total
    # Ah: the known A with the state-column unknowns filled in.
    for i in range(n):
        for j in range(n):
            A[i, j] = theta_known[i, j]
    for k in range(p):
        if cols[k] < n:
            A[rows[k], cols[k]] = q[k]
    # R_omega = R + Ah R Ah^T + E{C_eta M C_eta^T}  (16), exact form
    for i in range(n):
        for l in range(n):
            total = noise_var[i] if i == l else 0.0
            for j in range(n):
                total += A[i, j] * noise_var[j] * A[l, j]
            Rw[i, l] = total
    for a in range(p):
        if cols[a] < n:
            for b in range(p):
                if cols[b] == cols[a]:
                    Rw[rows[a], rows[b]] += noise_var[cols[a]] * M[a, b]
    # U = M C^T (p, n): column i sums the unknowns of row i.
    U[:, :] = 0.0
    for a in range(p):
        for k in range(p):
            U[a, rows[k]] += M[a, k] * c[k]
    # S = C M C^T + R_omega
    for i in range(n):
        for l in range(n):
            S[i, l] = Rw[i, l]
    for k in range(p):
        for i in range(n):
            S[rows[k], i] += c[k] * U[k, i]
    if not _cholesky_inverse(S, n, L, Linv, S_inv):
        return False, 0.0
    # K = M C^T S^-1 (p, n)
    for a in range(p):
        for i in range(n):
            total = 0.0
            for l in range(n):
                total += U[a, l] * S_inv[l, i]
            K[a, i] = total
    # nu = z - C q
    for i in range(n):
        nu_out[i] = z[i]
    for k in range(p):
        nu_out[rows[k]] -= c[k] * q[k]
    nis = 0.0
    for i in range(n):
        for l in range(n):
            nis += nu_out[i] * S_inv[i, l] * nu_out[l]
    for a in range(p):
        total = q[a]
        for i in range(n):
            total += K[a, i] * nu_out[i]
        q_out[a] = total
    # Joseph form P+ = (I - K C) M (I - K C)^T + K R_omega K^T  (15), using C's sparsity:
    # T = M - K (C M), then (I - K C) M (I - K C)^T = T - (T C^T) K^T.
    CM[:, :] = 0.0
    for k in range(p):
        for b in range(p):
            CM[rows[k], b] += c[k] * M[k, b]
    for a in range(p):
        for b in range(p):
            total = M[a, b]
            for i in range(n):
                total -= K[a, i] * CM[i, b]
            T[a, b] = total
    TC[:, :] = 0.0
    for a in range(p):
        for k in range(p):
            TC[a, rows[k]] += T[a, k] * c[k]
    for a in range(p):
        for i in range(n):
            total = 0.0
            for l in range(n):
                total += K[a, l] * Rw[l, i]
            KR[a, i] = total
    for a in range(p):
        for b in range(a + 1):
            left = T[a, b]
            right = T[b, a]
            extra = 0.0
            for i in range(n):
                left -= TC[a, i] * K[b, i]
                right -= TC[b, i] * K[a, i]
                extra += KR[a, i] * K[b, i]
            value = 0.5 * (left + right) + extra     # symmetrised, as the numpy path
            P_out[a, b] = value
            P_out[b, a] = value
    if bias_reduction:
        # (21), exact form: q+ += P+ g, g_k = sigma_{c_k}^2 (R_omega^-1 Ah)_{r_k c_k}
        if not _cholesky_inverse(Rw, n, L, Linv, W):
            return False, nis
        for k in range(p):
            g[k] = 0.0
            if cols[k] < n:
                total = 0.0
                for l in range(n):
                    total += W[rows[k], l] * A[l, cols[k]]
                g[k] = noise_var[cols[k]] * total
        for a in range(p):
            total = 0.0
            for b in range(p):
                total += P_out[a, b] * g[b]
            q_out[a] += total
    return True, nis


def _mv_step_one(q, P, phi, y_next, theta_known, rows, cols, n, noise_var, Q, use_Q, bias_reduction,
                 q_out, P_out, nu_out):
    return _mv_step(q, P, phi, y_next, theta_known, rows, cols, n, noise_var, Q, use_Q, bias_reduction,
                    q_out, P_out, nu_out, _workspace(q.shape[0], n))


def _mv_step_batch(q, P, phi, y_next, theta_known, rows, cols, n, noise_var, Q, use_Q, bias_reduction,
                   q_out, P_out, ok_out):
    """The kernel over a leading run axis (runs whose pair is not finite are left unchanged)."""
    nu = np.empty(n)
    work = _workspace(q.shape[1], n)
    for r in range(q.shape[0]):
        finite = True
        for j in range(phi.shape[1]):
            if not np.isfinite(phi[r, j]):
                finite = False
        for i in range(n):
            if not np.isfinite(y_next[r, i]):
                finite = False
        if not finite:
            q_out[r] = q[r]
            P_out[r] = P[r]
            ok_out[r] = 2
            continue
        ok, _ = _mv_step(q[r], P[r], phi[r], y_next[r], theta_known, rows, cols, n, noise_var, Q, use_Q,
                         bias_reduction, q_out[r], P_out[r], nu, work)
        ok_out[r] = 1 if ok else 0


if AVAILABLE:
    _cholesky_inverse = numba.njit(cache=True)(_cholesky_inverse)
    _workspace = numba.njit(cache=True)(_workspace)
    _mv_step = numba.njit(cache=True)(_mv_step)
    _mv_step_one = numba.njit(cache=True)(_mv_step_one)
    _mv_step_batch = numba.njit(cache=True)(_mv_step_batch)


def mv_step(structure, q, P, phi, y_next, noise_var, Q, bias_reduction):
    """(q+, P+, nu, nis) of one update, or None when S or R_omega is not positive definite."""
    p, n = q.shape[0], structure.n_states
    q_out, P_out, nu = np.empty(p), np.empty((p, p)), np.empty(n)
    ok, nis = _mv_step_one(q, P, phi, y_next, structure.theta_known, structure.rows, structure.cols, n, noise_var,
                           Q if Q is not None else _NO_Q, Q is not None, bias_reduction, q_out, P_out, nu)
    return (q_out, P_out, nu, nis) if ok else None


def mv_step_batch(structure, q, P, phi, y_next, noise_var, Q, bias_reduction):
    """(q+, P+, status) over runs; status 1 updated, 2 skipped (non-finite pair), 0 failed."""
    q_out, P_out = np.empty_like(q), np.empty_like(P)
    status = np.empty(q.shape[0], dtype=np.int64)
    _mv_step_batch(q, P, phi, y_next, structure.theta_known, structure.rows, structure.cols, structure.n_states,
                   noise_var, Q if Q is not None else _NO_Q, Q is not None, bias_reduction, q_out, P_out, status)
    return q_out, P_out, status


_NO_Q = np.zeros((1, 1))
