"""Compiled kernels of the minimum-variance update (numba), for the default form of the filter.

The same equations as :func:`~flightid.identification.minimum_variance.mv_update` for
``noise_model="exact"`` (either second moment, with or without bias reduction, constant or
random-walk parameters), written as loops over the structure's index arrays so that numba
compiles them:

    M       = P + Q                                                     (26)
    R_omega = R + Ah R Ah^T + E{C_eta X C_eta^T}                        (16), exact form
              (X = M conditional, or T - qh qh^T with the prior T of (29))
              (times the row coupling: 0 between known and identified rows, known_rows="independent")
    S       = C M C^T + R_omega,   K = M C^T S^-1                       (14)
    q+      = q + K (z - C q) (+ P+ g)                                  (9), (21)
    P+      = (I - K C) M (I - K C)^T + K R_omega K^T                   (15), Joseph form

with g_k = sigma_{c_k}^2 (R_omega^-1 Ah)_{r_k c_k} on state columns and, given a closed loop's
Sigma_u = E{u(k) eta(k)^T}, g_k = (R_omega^-1 Ah Sigma_u^T)_{r_k, c_k - n} on input columns.

The regressor C has one non-zero per column (unknown k lives in row r_k); the loops use that,
which is where the speed comes from besides compilation. C and z come from the caller, built
once by :func:`~flightid.identification.structure.regression_terms`. :func:`mv_step` serves one
run (``MinimumVariance``); :func:`mv_step_soa` serves a batch with the run axis last, so that each
scalar step becomes a SIMD loop over runs (``BatchedEstimator``). They are one update in two
memory layouts, kept apart because the runs-last one costs about twice as much for a single run
(``flightid bench`` measures both; the README quotes the figure). The batch kernel also leaves out
the known rows when nothing couples them to the identified ones (:func:`soa_layout`). Tests check
both against the numpy path to 1e-10. Without numba, flightid uses the numpy path.
"""

from __future__ import annotations

import numpy as np

from flightid.compiled import AVAILABLE, jit
from flightid.compiled import carve as _carve
from flightid.compiled import cholesky_inverse as _cholesky_inverse
from flightid.identification.structure import pseudo_measurement_entry

__all__ = ["AVAILABLE", "fixed_arguments", "mv_step", "mv_step_soa", "soa_layout"]


@jit
def _mv_step(q, P, phi, y_next, cross, T0, theta_known, rows, cols, n, noise_var, coupling, Q, use_Q, bias_reduction,
             use_cross, prior, q_out, P_out, nu_out):
    """(ok, nis) of one MV update, q+, P+ and nu written into the caller's q_out (p,), P_out (p, p)
    and nu_out (n,); ok False: S or R_omega not SPD. (Scratch arrays are made here, results go to
    arrays the caller made: a compiled call hands back each array it returns at a cost of about
    1.5 us, more than the caller's np.empty and far more than making scratch inside.)"""
    p = q.shape[0]
    # One scratch block carved into the matrices below: a fresh array each costs more than its arithmetic.
    work = np.empty(2 * p * p + p + 5 * p * n + 8 * n * n)
    M, at = _carve(work, 0, p, p)
    T, at = _carve(work, at, p, p)
    c, at = work[at:at + p], at + p
    U, at = _carve(work, at, p, n)
    K, at = _carve(work, at, p, n)
    KR, at = _carve(work, at, p, n)
    TC, at = _carve(work, at, p, n)
    CM, at = _carve(work, at, n, p)
    A, at = _carve(work, at, n, n)
    Rw, at = _carve(work, at, n, n)
    S, at = _carve(work, at, n, n)
    L, at = _carve(work, at, n, n)
    Linv, at = _carve(work, at, n, n)
    S_inv, at = _carve(work, at, n, n)
    W, at = _carve(work, at, n, n)
    WA, at = _carve(work, at, n, n)
    # M = P + Q  (26)
    for a in range(p):
        for b in range(p):
            M[a, b] = P[a, b] + Q[a, b] if use_Q else P[a, b]
    # c_k = phi[cols[k]]: the only non-zero of column k of C (3), in row r_k.
    for k in range(p):
        c[k] = phi[cols[k]]
    # Ah: the known A with the state-column unknowns filled in.
    for i in range(n):
        for j in range(n):
            A[i, j] = theta_known[i, j]
    for k in range(p):
        if cols[k] < n:
            A[rows[k], cols[k]] = q[k]
    # R_omega = R + Ah R Ah^T + E{C_eta X C_eta^T}  (16), exact form, X = M or T - qh qh^T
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
                    X = T0[a, b] - q[a] * q[b] if prior else M[a, b]
                    Rw[rows[a], rows[b]] += noise_var[cols[a]] * X
    for i in range(n):
        for l in range(n):
            Rw[i, l] *= coupling[i, l]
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
        nu_out[i] = pseudo_measurement_entry(theta_known, i, phi, y_next[i])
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
        # (21), exact form: q+ += P+ g with g from W A, W = R_omega^-1
        g = np.empty(p)
        if not _cholesky_inverse(Rw, n, L, Linv, W):
            return False, nis
        for i in range(n):
            for j in range(n):
                total = 0.0
                for l in range(n):
                    total += W[i, l] * A[l, j]
                WA[i, j] = total
        for k in range(p):
            g[k] = 0.0
            if cols[k] < n:
                g[k] = noise_var[cols[k]] * WA[rows[k], cols[k]]
            elif use_cross:
                for j in range(n):
                    g[k] += WA[rows[k], j] * cross[cols[k] - n, j]
        for a in range(p):
            total = 0.0
            for b in range(p):
                total += P_out[a, b] * g[b]
            q_out[a] += total
    return True, nis


def fixed_arguments(config):
    """The arguments of :func:`mv_step` that stay the same from update to update (the structure's
    index arrays, the noise and the options), made once per estimator from its
    :class:`~flightid.identification.minimum_variance.MinimumVarianceConfig`."""
    s, Q = config.structure, config.process_noise
    return (s.theta_known, s.rows, s.cols, s.n_states, config.noise_var, config.row_coupling,
            Q if Q is not None else _NO_Q, Q is not None, config.corrects, config.closed_loop_correction)


def mv_step(q, P, phi, y_next, cross, fixed, T=None):
    """(q+, P+, nu, nis) of one update on the pair phi = [y(k); u(k)] -> y(k+1), or None when S or
    R_omega is not positive definite.
    ``cross`` is E{u eta^T} (m, n) of a closed loop, or None; ``T`` the prior second moment (29)
    when the config's ``second_moment`` is "prior"."""
    theta_known, rows, cols, n, noise_var, coupling, Q, use_Q, corrects, closed_loop = fixed
    use_cross = closed_loop and cross is not None
    p = q.shape[0]
    q_out, P_out, nu = np.empty(p), np.empty((p, p)), np.empty(n)
    ok, nis = _mv_step(q, P, phi, y_next, cross if use_cross else _NO_CROSS, _NO_T if T is None else T,
                       theta_known, rows, cols, n, noise_var, coupling, Q, use_Q, corrects, use_cross, T is not None,
                       q_out, P_out, nu)
    return (q_out, P_out, nu, nis) if ok else None


_NO_Q = np.zeros((1, 1))
_NO_CROSS = np.zeros((1, 1))
_NO_T = np.zeros((1, 1))


# ---------------------------------------------------------------------- runs as the inner axis
# The batch kernel below keeps the run axis last ("structure of arrays": q (p, R), P (p, p, R)):
# every scalar step of the update is a loop over runs, which the compiler turns into SIMD
# instructions. Same equations and order of operations per run as :func:`_mv_step`.

@jit
def _cholesky_inverse_soa(S, n, R, L, Linv, out, ok):
    """out[:, :, r] = S[:, :, r]^-1 for every run; ok[r] False where S[:, :, r] is not SPD."""
    for i in range(n):
        for j in range(i + 1):
            for r in range(R):
                L[i, j, r] = S[i, j, r]
            for k in range(j):
                for r in range(R):
                    L[i, j, r] -= L[i, k, r] * L[j, k, r]
            if i == j:
                for r in range(R):
                    if not L[i, i, r] > 0.0:
                        ok[r] = False
                        L[i, i, r] = 1.0
                    L[i, i, r] = np.sqrt(L[i, i, r])
            else:
                for r in range(R):
                    L[i, j, r] /= L[j, j, r]
    for i in range(n):
        for r in range(R):
            Linv[i, i, r] = 1.0 / L[i, i, r]
        for j in range(i):
            for r in range(R):
                Linv[i, j, r] = 0.0
            for k in range(j, i):
                for r in range(R):
                    Linv[i, j, r] -= L[i, k, r] * Linv[k, j, r]
            for r in range(R):
                Linv[i, j, r] /= L[i, i, r]
    for i in range(n):
        for j in range(i + 1):
            for r in range(R):
                out[i, j, r] = 0.0
            for k in range(i, n):
                for r in range(R):
                    out[i, j, r] += Linv[k, i, r] * Linv[k, j, r]
            for r in range(R):
                out[j, i, r] = out[i, j, r]


@jit
def _mv_batch_soa(q, P, c, z, cross, T0, good, theta_known, row_states, rows, cols, n, noise_var, coupling, Q,
                  use_Q, bias_reduction, use_cross, prior, q_out, P_out, status):
    """MV update of R runs at once: q (p, R), P (p, p, R), c (p, R) the non-zeros of C, z (nr, R),
    cross (m, n, R) E{u eta^T}, T0 (p, p, R) the prior second moment (when ``prior``); good[r]
    False for a run whose pair is not finite (its c and z zero). The update's rows are the states
    ``row_states`` (nr of the n), ``rows`` numbering them 0..nr-1 (:func:`soa_layout`).
    status[r]: 1 updated, 2 skipped (q, P kept), 0 failed (S or R_omega not SPD)."""
    p, R = q.shape
    nr = row_states.shape[0]
    M = P_out          # M = P + Q (26) is built in P_out, turned into T below and into P+ last
    for a in range(p):
        for b in range(p):
            if use_Q:
                for r in range(R):
                    M[a, b, r] = P[a, b, r] + Q[a, b]
            else:
                for r in range(R):
                    M[a, b, r] = P[a, b, r]
    A = np.empty((nr, n, R))                 # the update's rows of Ah
    for i in range(nr):
        for j in range(n):
            for r in range(R):
                A[i, j, r] = theta_known[row_states[i], j]
    for k in range(p):
        if cols[k] < n:
            for r in range(R):
                A[rows[k], cols[k], r] = q[k, r]
    Rw = np.zeros((nr, nr, R))
    for i in range(nr):
        for l in range(nr):
            if i == l:
                for r in range(R):
                    Rw[i, l, r] = noise_var[row_states[i]]
            for j in range(n):
                v = noise_var[j]
                for r in range(R):
                    Rw[i, l, r] += A[i, j, r] * v * A[l, j, r]
    for a in range(p):
        if cols[a] < n:
            v = noise_var[cols[a]]
            for b in range(p):
                if cols[b] == cols[a]:
                    if prior:
                        for r in range(R):
                            Rw[rows[a], rows[b], r] += v * (T0[a, b, r] - q[a, r] * q[b, r])
                    else:
                        for r in range(R):
                            Rw[rows[a], rows[b], r] += v * M[a, b, r]
    for i in range(nr):
        for l in range(nr):
            if coupling[i, l] == 0.0:
                for r in range(R):
                    Rw[i, l, r] = 0.0
    U = np.zeros((p, nr, R))
    for a in range(p):
        for k in range(p):
            i = rows[k]
            for r in range(R):
                U[a, i, r] += M[a, k, r] * c[k, r]
    S = Rw.copy()
    for k in range(p):
        for i in range(nr):
            for r in range(R):
                S[rows[k], i, r] += c[k, r] * U[k, i, r]
    ok = np.ones(R, dtype=np.bool_)
    L, Linv, S_inv = np.empty((nr, nr, R)), np.empty((nr, nr, R)), np.empty((nr, nr, R))
    _cholesky_inverse_soa(S, nr, R, L, Linv, S_inv, ok)
    K = np.zeros((p, nr, R))
    for a in range(p):
        for i in range(nr):
            for l in range(nr):
                for r in range(R):
                    K[a, i, r] += U[a, l, r] * S_inv[l, i, r]
    nu = np.empty((nr, R))
    for i in range(nr):
        for r in range(R):
            nu[i, r] = z[i, r]
    for k in range(p):
        i = rows[k]
        for r in range(R):
            nu[i, r] -= c[k, r] * q[k, r]
    for a in range(p):
        for r in range(R):
            q_out[a, r] = q[a, r]
        for i in range(nr):
            for r in range(R):
                q_out[a, r] += K[a, i, r] * nu[i, r]
    # C M is U^T (M is symmetric; the same products summed in the same order, so to the bit).
    T = M              # M is not needed any more: T = M - K (C M) overwrites it (in P_out)
    for a in range(p):
        for b in range(p):
            for i in range(nr):
                for r in range(R):
                    T[a, b, r] -= K[a, i, r] * U[b, i, r]
    TC = np.zeros((p, nr, R))
    for a in range(p):
        for k in range(p):
            i = rows[k]
            for r in range(R):
                TC[a, i, r] += T[a, k, r] * c[k, r]
    KR = np.zeros((p, nr, R))
    for a in range(p):
        for i in range(nr):
            for l in range(nr):
                for r in range(R):
                    KR[a, i, r] += K[a, l, r] * Rw[l, i, r]
    left = np.empty(R)
    right = np.empty(R)
    extra = np.empty(R)
    for a in range(p):
        for b in range(a + 1):
            for r in range(R):
                left[r] = T[a, b, r]
                right[r] = T[b, a, r]
                extra[r] = 0.0
            for i in range(nr):
                for r in range(R):
                    left[r] -= TC[a, i, r] * K[b, i, r]
                    right[r] -= TC[b, i, r] * K[a, i, r]
                    extra[r] += KR[a, i, r] * K[b, i, r]
            for r in range(R):
                value = 0.5 * (left[r] + right[r]) + extra[r]
                P_out[a, b, r] = value
                P_out[b, a, r] = value
    if bias_reduction:
        W = np.empty((nr, nr, R))
        _cholesky_inverse_soa(Rw, nr, R, L, Linv, W, ok)
        WA = np.zeros((nr, n, R))
        for i in range(nr):
            for j in range(n):
                for l in range(nr):
                    for r in range(R):
                        WA[i, j, r] += W[i, l, r] * A[l, j, r]
        g = np.zeros((p, R))
        for k in range(p):
            if cols[k] < n:
                v = noise_var[cols[k]]
                for r in range(R):
                    g[k, r] = v * WA[rows[k], cols[k], r]
            elif use_cross:
                for j in range(n):
                    for r in range(R):
                        g[k, r] += WA[rows[k], j, r] * cross[cols[k] - n, j, r]
        for a in range(p):
            for b in range(p):
                for r in range(R):
                    q_out[a, r] += P_out[a, b, r] * g[b, r]
    for r in range(R):
        status[r] = 2 if not good[r] else (1 if ok[r] else 0)
        if status[r] != 1:
            for a in range(p):
                q_out[a, r] = q[a, r]
                for b in range(p):
                    P_out[a, b, r] = P[a, b, r]


#: Runs per kernel call. Each scalar step of the update streams its (p, p, R) temporaries once;
#: for 10 000 runs one is 11 MB, beyond the core's cache, so larger batches go in blocks of
#: contiguous copies (measured: 0.36e6 -> 0.99e6 run-updates/s at 10 000 runs). Since the batch
#: works on the identified rows only, a block of 1024 runs still fits, and 1000 runs take one
#: call with no copies (about 10 % faster than blocks of 256 there).
RUNS_PER_BLOCK = 1024


def soa_layout(config) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(row_states, rows, coupling) of the batch kernel: the states whose rows the update needs,
    the unknowns' rows numbered among them, and R_omega's coupling between them.

    With known rows independent of the identified ones (``known_rows="independent"``), S and
    R_omega are block-diagonal and the known rows' block changes neither K, q+ nor P+ (C has no
    entry there, so K's columns on them are zero), so the batch drops it: for FC2 the update works
    on 2 rows instead of 4, the same figures to rounding at half the cost. Otherwise every row.
    """
    s, coupling = config.structure, config.row_coupling
    identified = np.unique(s.rows)
    known = np.setdiff1d(np.arange(s.n_states), identified)
    row_states = identified if not coupling[np.ix_(identified, known)].any() else np.arange(s.n_states)
    number = np.full(s.n_states, -1)
    number[row_states] = np.arange(len(row_states))
    return row_states, number[s.rows], np.ascontiguousarray(coupling[np.ix_(row_states, row_states)])


def mv_step_soa(config, q, P, c, z, cross, good, layout=None, T=None):
    """(q+ (p, R), P+ (p, p, R), status (R,)) for runs on the last axis: c (p, R) the non-zeros
    of C, z (nr, R) the pseudo-measurement on the layout's rows, cross
    (m, n, R) or None, good (R,) the runs whose pair is finite; ``layout`` is :func:`soa_layout`
    of ``config`` (made here if not given); ``T`` (p, p, R) the prior second moment (29) when the
    config's ``second_moment`` is "prior"."""
    layout = soa_layout(config) if layout is None else layout
    runs = q.shape[1]
    if runs <= RUNS_PER_BLOCK:
        return _mv_block(config, layout, q, P, c, z, cross, T, good)
    q_out, P_out, status = np.empty_like(q), np.empty_like(P), np.empty(runs, dtype=np.int64)
    for start in range(0, runs, RUNS_PER_BLOCK):
        block = slice(start, start + RUNS_PER_BLOCK)
        q_out[:, block], P_out[:, :, block], status[block] = _mv_block(
            config, layout,
            *(None if a is None else np.ascontiguousarray(a[..., block]) for a in (q, P, c, z, cross, T)),
            good[block])
    return q_out, P_out, status


def _mv_block(config, layout, q, P, c, z, cross, T, good):
    s, Q = config.structure, config.process_noise
    row_states, rows, coupling = layout
    q_out, P_out = np.empty_like(q), np.empty_like(P)
    status = np.empty(q.shape[1], dtype=np.int64)
    use_cross = config.closed_loop_correction and cross is not None
    _mv_batch_soa(q, P, c, z, cross if use_cross else _NO_CROSS_SOA, _NO_T_SOA if T is None else T, good,
                  s.theta_known, row_states, rows, s.cols, s.n_states, config.noise_var, coupling,
                  Q if Q is not None else _NO_Q, Q is not None, config.corrects, use_cross, T is not None,
                  q_out, P_out, status)
    return q_out, P_out, status


_NO_CROSS_SOA = np.zeros((1, 1, 1))
_NO_T_SOA = np.zeros((1, 1, 1))
