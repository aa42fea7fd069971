"""Many independent runs of one identifier at once: a leading run axis, vectorised over it.

Monte Carlo campaigns run the same small filter (12 unknowns for FC2) over hundreds of noise
draws; per-update Python overhead, not arithmetic, decides their speed. :class:`BatchedEstimator`
wraps a configured single-run :class:`MinimumVariance` or :class:`WeightedLeastSquares` and
applies the very same equations, through the same kernels, to stacked arrays: q (R, p),
P (R, p, p), samples (R, n). It equals the single-run estimator run by run (to rounding).

Supported: MV with or without bias reduction, constant or random-walk parameters, both second
moments and both noise models; WLS with forgetting. Not batched: MV's on-line noise estimation.
A run whose pair holds a NaN or Inf is skipped (its q and P kept, its ``skipped`` count raised),
the others update.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightid.compiled import jit
from flightid.errors import InputError
from flightid.identification import kernels
from flightid.identification.base import InnovationCovarianceError, regression_step
from flightid.identification.least_squares import WeightedLeastSquares
from flightid.identification.minimum_variance import MinimumVariance, mv_update
from flightid.identification.structure import check_shape, pseudo_measurement_entry, regression_terms

__all__ = ["BatchEstimate", "BatchedEstimator"]


@dataclass(frozen=True)
class BatchEstimate:
    """Estimates of R runs: ``q`` (R, p), ``P`` (R, p, p), ``T`` (R, p, p) for the prior second
    moment (else None), ``updates`` (one count for all), ``skipped`` (R,) per run."""

    q: np.ndarray
    P: np.ndarray
    updates: int
    skipped: np.ndarray
    T: np.ndarray | None = None

    @property
    def runs(self) -> int:
        return self.q.shape[0]


class BatchedEstimator:
    """The single-run ``estimator``'s equations over a leading run axis.

    Parameters
    ----------
    estimator : MinimumVariance or WeightedLeastSquares
        A configured single-run estimator: its structure, noise and options (for MV its public
        :attr:`~MinimumVariance.config`) are used as they are.

    Examples
    --------
    >>> import numpy as np
    >>> from flightid.identification import ParameterStructure, MinimumVariance
    >>> from flightid.identification.batched import BatchedEstimator
    >>> s = ParameterStructure(mask=np.array([[True, True]]), theta=np.zeros((1, 2)))
    >>> batch = BatchedEstimator(MinimumVariance(structure=s, noise_std=[0.01]))
    >>> est = batch.initial(q0=np.full((3, 2), 0.5))
    >>> est = batch.update(est, y=np.ones((3, 1)), u=np.ones((3, 1)), y_next=np.full((3, 1), 1.8))
    >>> est.q.shape, est.updates
    ((3, 2), 1)
    """

    def __init__(self, estimator: MinimumVariance | WeightedLeastSquares) -> None:
        if isinstance(estimator, MinimumVariance):
            if estimator.estimate_noise:
                raise InputError("BatchedEstimator: MV with estimate_noise=True is not batched; "
                                 "use the single-run estimator.")
        elif not isinstance(estimator, WeightedLeastSquares):
            raise InputError("BatchedEstimator batches MinimumVariance and WeightedLeastSquares, "
                             f"not {type(estimator).__name__}.")
        self.estimator = estimator
        self.structure = estimator.structure
        self.ell = estimator.ell
        self._compiled = getattr(estimator, "compiled", False)
        self._layout = kernels.soa_layout(estimator.config) if self._compiled else None

    def initial(self, *, q0: np.ndarray, P0: np.ndarray | None = None) -> BatchEstimate:
        """Start R runs from ``q0`` (R, p) with ``P0`` (R, p, p) (default: each run's single-run default)."""
        p = self.structure.n_unknowns
        q0 = np.asarray(q0, dtype=float)
        if q0.ndim != 2:
            raise InputError(f"Dimensions of `q0` {q0.shape} are inconsistent. Expected (runs, {p}).")
        check_shape(q0, "q0", (q0.shape[0], p))
        starts = [self.estimator.initial(q0=q, P0=None if P0 is None else P0[i]) for i, q in enumerate(q0)]
        P = np.array([s.P for s in starts])
        T = np.array([s.state["T"] for s in starts]) if "T" in starts[0].state else None
        return BatchEstimate(q=q0.copy(), P=P, updates=0, skipped=np.zeros(len(q0), dtype=int), T=T)

    def update(self, estimate: BatchEstimate, *, y: np.ndarray, u: np.ndarray, y_next: np.ndarray,
               input_noise_cross_covariance: np.ndarray | None = None) -> BatchEstimate:
        """One identification on every run's pair (y(k), u(k)) -> y(k+1): arrays (R, n), (R, m), (R, n);
        ``input_noise_cross_covariance`` (R, m, n) as for the single-run update."""
        s, R = self.structure, estimate.runs
        n, m = s.n_states, s.n_inputs
        for name, value, width in (("y", y, n), ("u", u, m), ("y_next", y_next, n)):
            if np.shape(value) != (R, width):
                check_shape(np.asarray(value), name, (R, width))
        cross = input_noise_cross_covariance
        if cross is not None and np.shape(cross) != (R, m, n):
            check_shape(np.asarray(cross), "input_noise_cross_covariance", (R, m, n))
        q, P, T = estimate.q, estimate.P, estimate.T
        if self._compiled:
            # The kernel keeps runs on the last axis (SIMD over runs) and takes C's non-zeros,
            # phi[cols] (3); the estimate's q and P are views of its output, so chained updates
            # hand the arrays back without a copy.
            c, z, good = _soa_inputs(np.asarray(y, dtype=float), np.asarray(u, dtype=float),
                                            np.asarray(y_next, dtype=float), s.theta_known, s.cols, self._layout[0])
            q_new, P_new, status = kernels.mv_step_soa(
                self.estimator.config, np.ascontiguousarray(q.T), np.ascontiguousarray(P.transpose(1, 2, 0)),
                c, z, None if cross is None else np.ascontiguousarray(cross.transpose(1, 2, 0)), good, self._layout,
                None if T is None else np.ascontiguousarray(T.transpose(1, 2, 0)))
            if np.any(status == 0):
                raise InnovationCovarianceError(
                    f"The innovation covariance or R_omega of runs {np.flatnonzero(status == 0).tolist()} is not "
                    "positive definite (Cholesky failed).")
            Q = self.estimator.config.process_noise
            if T is not None and Q is not None:
                T = np.where((status == 1)[:, None, None], T + Q, T)          # T(k) = T(k-1) + Q  (29)
            return BatchEstimate(q=q_new.T, P=P_new.transpose(2, 0, 1), updates=estimate.updates + 1,
                                 skipped=estimate.skipped + (status == 2), T=T)
        phi = np.concatenate((y, u), axis=1)
        y_next = np.asarray(y_next, dtype=float)
        good = np.isfinite(phi).all(axis=1) & np.isfinite(y_next).all(axis=1)
        if not good.all():
            phi = np.where(good[:, None], phi, 0.0)
            y_next = np.where(good[:, None], y_next, 0.0)
        C, z = regression_terms(s, phi, y_next)                   # (R, n, p), (R, n)   (3), (7)
        if isinstance(self.estimator, WeightedLeastSquares):
            forgetting = self.estimator.forgetting
            M = P if forgetting == 1.0 else P / forgetting
            q_new, P_new, _, _ = regression_step(q, M, C, z, self.estimator.R)
            T_new = None
        else:
            q_new, P_new, _, _, T_new = mv_update(self.estimator.config, q, P, C, z, T=T,
                                                  input_noise_cross_covariance=cross)
        if not good.all():
            q_new = np.where(good[:, None], q_new, q)
            P_new = np.where(good[:, None, None], P_new, P)
            if T_new is not None:
                T_new = np.where(good[:, None, None], T_new, T)
        return BatchEstimate(q=q_new, P=P_new, updates=estimate.updates + 1, skipped=estimate.skipped + ~good,
                             T=T_new)


@jit
def _soa_inputs(y, u, y_next, theta_known, cols, row_states):
    """(c (p, R), z (nr, R), good (R,)) of R pairs given run by run: y (R, n), u (R, m), y_next (R, n).

    c are C's non-zeros, phi[cols] (3); z the pseudo-measurement (7) on the update's rows
    ``row_states``; a run whose pair holds a NaN or Inf is not ``good``, and its c and z are zero.
    One pass in place of a dozen numpy calls, which cost a batch of 1000 runs as much as a
    third of its update.
    """
    R, n = y.shape
    m, p, nr = u.shape[1], cols.shape[0], row_states.shape[0]
    c, z, good = np.empty((p, R)), np.empty((nr, R)), np.ones(R, dtype=np.bool_)
    phi = np.empty(n + m)
    for r in range(R):
        for j in range(n):
            phi[j] = y[r, j]
        for j in range(m):
            phi[n + j] = u[r, j]
        finite = True
        for j in range(n + m):
            finite = finite and np.isfinite(phi[j])
        for j in range(n):
            finite = finite and np.isfinite(y_next[r, j])
        if not finite:
            good[r] = False
            c[:, r] = 0.0
            z[:, r] = 0.0
            continue
        for k in range(p):
            c[k, r] = phi[cols[k]]
        for i in range(nr):
            z[i, r] = pseudo_measurement_entry(theta_known, row_states[i], phi, y_next[r, row_states[i]])
    return c, z, good
