"""Identification of recorded data with one call: :func:`identify` (a public contract)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from flightid.errors import InputError
from flightid.identification.base import ParameterEstimate
from flightid.identification.registry import make_estimator
from flightid.identification.structure import ParameterStructure

__all__ = ["IdentificationResult", "identify"]


@dataclass(frozen=True, eq=False)
class IdentificationResult:
    """What :func:`identify` returns.

    Attributes
    ----------
    theta : ndarray (n, n+m)
        Final [A B]; known entries as given.
    P : ndarray (p, p)
        Final covariance of the unknowns (row-major order of the mask).
    history : ndarray (number of pairs, p)
        q after each scheduled pair (a skipped pair repeats the previous row).
    estimate : ParameterEstimate
        The final estimate value (``updates``, ``skipped``, ``diagnostics``, ...).
    method : str
    options : Mapping
        Every choice the run used (``estimator.options``).
    sample_index : ndarray of int (number of pairs,)
        k of each pair (y(k), u(k)) -> y(k+1) in ``history``.
    """

    theta: np.ndarray
    P: np.ndarray
    history: np.ndarray
    estimate: ParameterEstimate
    method: str
    options: Mapping[str, Any]
    sample_index: np.ndarray

    @property
    def names(self) -> tuple[str, ...]:
        return self.estimate.structure.names

    @property
    def std(self) -> np.ndarray:
        """Standard errors sqrt(diag P) of the unknowns."""
        return np.sqrt(np.diag(self.P))


def identify(y, u, structure: ParameterStructure, method: str = "mv", *, noise_std, theta0=None,
             P0=None, ell: int | None = None, **options) -> IdentificationResult:
    """Identify the unknown entries of [A B] from recorded states and inputs.

    The pairs (y(k), u(k)) -> y(k+1) for k = 0, ell, 2 ell, ... < N are fed in order to the
    estimator ``method`` (docs/method.md section 3: disjoint pairs for ell >= 2).

    Parameters
    ----------
    y : array_like (N+1, n)
        Measured states y(k) = x(k) + eta(k) (eq. 2).
    u : array_like (N, m)
        Inputs u(k) (known exactly).
    structure : ParameterStructure
        Unknown entries and the values of the known ones.
    method : {"mv", "wls", "ekf", "sa", "bcls", "iv"}
    noise_std : array_like (n,) or float
        Measurement-noise standard deviations sigma.
    theta0 : array_like (n, n+m), optional
        Initial [A B] (its unknown entries start the estimate; default zeros).
    P0 : array_like (p, p) or float, optional
        Initial covariance (default :func:`flightid.identification.base.default_P0`).
    ell : int, optional
        Identification period; default the method's (2 for "mv", 1 for the others).
    **options
        Keyword options of the method (e.g. ``bias_reduction=True`` for "mv").

    Returns
    -------
    IdentificationResult

    Examples
    --------
    >>> import numpy as np
    >>> from flightid.identification import ParameterStructure, identify
    >>> theta = np.array([[0.9, 0.5]])                      # x(k+1) = 0.9 x(k) + 0.5 u(k)
    >>> rng = np.random.default_rng(0)
    >>> u = np.sign(np.sin(0.3 * np.arange(400)))[:, None]
    >>> x = np.zeros(401)
    >>> for k in range(400):
    ...     x[k + 1] = 0.9 * x[k] + 0.5 * u[k, 0]
    >>> y = (x + 0.01 * rng.standard_normal(401))[:, None]
    >>> structure = ParameterStructure(mask=np.ones((1, 2), bool), theta=np.zeros((1, 2)))
    >>> result = identify(y, u, structure, method="mv", noise_std=[0.01], theta0=[[0.45, 0.25]])
    >>> np.allclose(result.theta, theta, atol=0.02), result.history.shape
    (True, (200, 2))
    """
    if not isinstance(structure, ParameterStructure):
        raise InputError(f"`structure` must be a ParameterStructure, got {type(structure).__name__}.")
    n, m = structure.n_states, structure.n_inputs
    y = np.asarray(y, dtype=float)
    u = np.asarray(u, dtype=float)
    if u.ndim != 2 or u.shape[1] != m:
        raise InputError(f"Dimensions of `u` {u.shape} are inconsistent. Expected (N, {m}).")
    N = u.shape[0]
    if y.shape != (N + 1, n):
        raise InputError(f"Dimensions of `y` {y.shape} are inconsistent. Expected ({N + 1}, {n}) "
                         f"(one more sample than `u` {u.shape}).")
    estimator = make_estimator(method, structure=structure, noise_std=noise_std, ell=ell, **options)
    estimate = estimator.initial(theta0=theta0, P0=P0)
    ks = np.arange(0, N, estimator.ell)
    history = np.empty((ks.size, structure.n_unknowns))
    for i, k in enumerate(ks.tolist()):
        estimate = estimator.update(estimate, y=y[k], u=u[k], y_next=y[k + 1])
        history[i] = estimate.q
    return IdentificationResult(theta=estimate.theta, P=estimate.P, history=history, estimate=estimate,
                                method=method, options=estimator.options, sample_index=ks)
