"""Identification of recorded data with one call: :func:`identify` (a public contract).

Recorded data have holes of three kinds, and each skips exactly the pairs it touches:

- a value the sensors did not give (NaN or infinite): the estimator skips the pair itself;
- a sample missing from the record: given the rows' times, :func:`sample_numbers` places each
  row on the sample grid k T, and a pair with an end in a gap is skipped and counted, never
  bridged as if its two rows were one sample apart;
- a pair the caller knows is bad (``pair_valid``: e.g. one the recording's own monitor refused).

At least as many usable pairs as unknowns are required.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from flightid.errors import InputError
from flightid.identification.base import ParameterEstimate
from flightid.identification.information import bound_std, equation_error_information, reachable_fit
from flightid.identification.registry import make_estimator
from flightid.identification.structure import ParameterStructure

__all__ = ["IdentificationResult", "equation_error_bound", "identify", "sample_numbers"]

#: How far a row's time may lie from its point of the sample grid, as a fraction of T.
GRID_TOLERANCE = 0.01
#: The longest sample grid a record may span, in samples per row it holds (a time far off is an error).
MAX_SAMPLES_PER_ROW = 100
#: Rows named in an error about times, at most.
NAMED_ROWS = 5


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
        k of each scheduled pair (y(k), u(k)) -> y(k+1) in ``history``, counted in samples from
        the first row.
    history_std : ndarray (number of pairs, p)
        sqrt(diag P) after each scheduled pair.
    absorbed : ndarray of bool (number of pairs,)
        Whether the estimator absorbed each scheduled pair (``estimate.skipped`` counts the others).
    sample_time : float or None
        T, s (None when neither it nor the times were given).
    start_time : float
        The first row's time (0 when no times were given).
    pairs_across_gaps : int
        Scheduled pairs skipped because an end of theirs is missing from the record.
    pairs_refused : int
        Scheduled pairs skipped because ``pair_valid`` said so.
    row_sample : ndarray of int (N+1,) or None
        k of each row of ``y`` (its place on the sample grid).
    """

    theta: np.ndarray
    P: np.ndarray
    history: np.ndarray
    estimate: ParameterEstimate
    method: str
    options: Mapping[str, Any]
    sample_index: np.ndarray
    history_std: np.ndarray | None = None
    absorbed: np.ndarray | None = None
    sample_time: float | None = None
    start_time: float = 0.0
    pairs_across_gaps: int = 0
    pairs_refused: int = 0
    row_sample: np.ndarray | None = None

    @property
    def names(self) -> tuple[str, ...]:
        return self.estimate.structure.names

    @property
    def std(self) -> np.ndarray:
        """Standard errors sqrt(diag P) of the unknowns."""
        return np.sqrt(np.diag(self.P))

    @property
    def pairs_missing_values(self) -> int:
        """Scheduled pairs skipped because a value was NaN or infinite."""
        return self.estimate.skipped - self.pairs_across_gaps - self.pairs_refused

    def pairs_text(self, *, refused: str = "refused") -> str:
        """What became of the scheduled pairs, in words (``refused``: how to name the pairs ``pair_valid`` refused)."""
        estimate, ell = self.estimate, self.options.get("ell")
        lines = [f"method {self.method}: {estimate.updates} updates, {estimate.skipped} skipped, of "
                 f"{len(self.sample_index)} pairs scheduled (one in {ell} of the {self.row_sample[-1]} samples"
                 + ("" if self.sample_time is None else f", T = {self.sample_time:g} s") + ")"]
        row_time = self.start_time + self.row_sample * (self.sample_time or 1.0)
        gaps = [f"{row_time[i]:g}-{row_time[i + 1]:g} s" for i in np.flatnonzero(np.diff(self.row_sample) > 1)]
        skipped = {f"{self.pairs_missing_values} with a missing value": self.pairs_missing_values,
                   f"{self.pairs_across_gaps} across {len(gaps)} gap(s) in the record ({', '.join(gaps[:3])}"
                   f"{', ...' * (len(gaps) > 3)})": self.pairs_across_gaps,
                   f"{self.pairs_refused} {refused}": self.pairs_refused}
        if estimate.skipped:
            lines.append("  skipped: " + ", ".join(text for text, count in skipped.items() if count))
        return "\n".join(lines)

    def matrices_text(self) -> str:
        """A and B as text, each identified entry with its standard error, the others marked known."""
        structure = self.estimate.structure
        n, m = structure.n_states, structure.n_inputs
        names = structure.state_names + structure.input_names
        std = np.full((n, n + m), np.nan)
        std[structure.mask] = self.std
        width = max(len(name) for name in names) + 1
        lines = []
        for label, columns in (("A", range(n)), ("B", range(n, n + m))):
            lines += [f"{label}:", " " * (width + 1) + "".join(f"{names[j]:>22}" for j in columns)]
            for i in range(n):
                cells = [f"{self.theta[i, j]:>10.5f} +- {std[i, j]:<8.5f}" if structure.mask[i, j]
                         else f"{self.theta[i, j]:>10.5f} {'(known)':<11}" for j in columns]
                lines.append(f"{structure.state_names[i]:>{width}} " + "".join(f"{cell:>22}" for cell in cells))
        return "\n".join(lines)

    @property
    def end_times(self) -> np.ndarray:
        """The time of each scheduled pair's second sample, when ``history`` holds its estimate
        (in samples from the first row when no times were given)."""
        step = 1.0 if self.sample_time is None else self.sample_time
        return self.start_time + (self.sample_index + 1) * step


def _row(index: int) -> str:
    return f"row {index}"


def sample_numbers(sample_times, *, sample_time: float | None = None,
                   row_label: Callable[[int], str] = _row) -> tuple[np.ndarray, float]:
    """Each row's place k on the sample grid t0 + k T, and T.

    Parameters
    ----------
    sample_times : array_like (rows,)
        The time of each row, increasing; rows may be missing (a gap is a step of several T).
    sample_time : float, optional
        T when it is known; default inferred: the median of the steps that are one sample long
        (counted on the smallest step), to 12 significant digits.
    row_label : callable, optional
        How an error names row i (default ``"row i"``; a file reader passes its line numbers).

    Returns
    -------
    k : ndarray of int (rows,)
        k of each row, 0 for the first, strictly increasing.
    T : float

    Raises
    ------
    InputError
        A time that is not finite; two rows with the same time; a time before its predecessor's;
        times off the grid by more than ``GRID_TOLERANCE`` T (irregular sampling), naming the rows.
    """
    times = np.asarray(sample_times, dtype=float)
    if times.ndim != 1 or times.size < 2:
        raise InputError(f"`sample_times` has shape {times.shape}. Expected (rows,) with at least 2 rows.")
    not_finite = np.flatnonzero(~np.isfinite(times))
    if not_finite.size:
        i = int(not_finite[0])
        raise InputError(f"{row_label(i)}: time {times[i]:g} is not a finite number; expected the time of every row")
    with np.errstate(over="ignore", invalid="ignore"):
        steps = np.diff(times)
        if not np.all(np.isfinite(steps)):
            raise InputError(f"{row_label(0)} to {row_label(times.size - 1)}: times span more than a float holds; "
                             "expected times in seconds")
        same = np.flatnonzero(steps == 0)
        if same.size:
            i = int(same[0])
            raise InputError(f"{row_label(i)} and {row_label(i + 1)}: the same time {times[i]:.9g}; expected "
                             "strictly increasing times, one row per sample")
        back = np.flatnonzero(steps < 0)
        if back.size:
            i = int(back[0])
            raise InputError(f"{row_label(i + 1)}: time {times[i + 1]:.9g} is before {row_label(i)}'s "
                             f"{times[i]:.9g}; expected increasing times")
        elapsed = times - times[0]
        if sample_time is None:
            single = steps[np.rint(steps / steps.min()) == 1]        # the steps of one sample (the others: gaps)
            sample_time = float(f"{np.median(single):.12g}")     # (decimal times: no float noise in T)
        elif not (np.isfinite(sample_time) and sample_time > 0):
            raise InputError(f"`sample_time` is {sample_time!r}. Expected a number > 0.")
        grid = np.rint(elapsed / sample_time)
        if grid[-1] > MAX_SAMPLES_PER_ROW * times.size:
            raise InputError(f"{row_label(0)} to {row_label(times.size - 1)}: {times.size} rows span "
                             f"{grid[-1]:.3g} samples of T = {sample_time:.9g}; expected a record whose "
                             f"gaps hold fewer than {MAX_SAMPLES_PER_ROW} samples per row")
        off = np.abs(elapsed - grid * sample_time) > GRID_TOLERANCE * sample_time
        off[1:] |= np.diff(grid) < 1
    if off.any():
        rows = np.flatnonzero(off)
        named = ", ".join(f"{row_label(int(i))} ({times[i]:.9g})" for i in rows[:NAMED_ROWS])
        more = f" and {rows.size - NAMED_ROWS} more" if rows.size > NAMED_ROWS else ""
        raise InputError(f"{named}{more}: not on the sample grid {times[0]:.9g} + k T, T = {sample_time:.9g}; "
                         "expected regular sampling (whole multiples of T; missing rows are allowed)")
    return grid.astype(np.int64), float(sample_time)


def identify(y, u, structure: ParameterStructure, method: str = "mv", *, noise_std, theta0=None, q0=None,
             P0=None, ell: int | None = None, first_pair: int = 0, sample_times=None,
             sample_time: float | None = None, pair_valid=None, input_noise_cross_covariance=None,
             **options) -> IdentificationResult:
    """Identify the unknown entries of [A B] from recorded states and inputs.

    The pairs (y(k), u(k)) -> y(k+1) for k = first_pair, first_pair + ell, ... are fed in order
    to the estimator ``method`` (docs/method.md section 3: disjoint pairs for ell >= 2); k counts
    samples from the first row (rows, without ``sample_times``).

    Parameters
    ----------
    y : array_like (N+1, n)
        Measured states y(k) = x(k) + eta(k) (eq. 2), one row per recorded sample.
    u : array_like (N, m)
        u[i]: the input of the pair from row i to row i+1 (known exactly).
    structure : ParameterStructure
        Unknown entries and the values of the known ones.
    method : {"mv", "wls", "ekf", "sa", "bcls", "iv", "decoupled"}
    noise_std : array_like (n,) or float
        Measurement-noise standard deviations sigma.
    theta0 : array_like (n, n+m), optional
        Initial [A B] (its unknown entries start the estimate; default zeros).
    q0 : array_like (p,), optional
        The initial unknowns directly (instead of ``theta0``).
    P0 : array_like (p, p) or float, optional
        Initial covariance (default :func:`flightid.identification.base.default_P0`).
    ell : int, optional
        Identification period; default the method's (2 for "mv", 1 for the others).
    first_pair : int, default 0
        k of the first scheduled pair, 0 <= first_pair < ell (a closed loop that identifies at
        the samples k = ell, 2 ell, ... schedules the pairs from ell - 1).
    sample_times : array_like (N+1,), optional
        Each row's time, s: the rows are placed on the sample grid (:func:`sample_numbers`), and a
        pair with an end missing from the record is skipped (``pairs_across_gaps``).
    sample_time : float, optional
        T, s; default inferred from ``sample_times``.
    pair_valid : array_like of bool (N,), optional
        False: the pair from row i to row i+1 is skipped (``pairs_refused``).
    input_noise_cross_covariance : array_like (N, m, n), optional
        E{u(k) eta(k)^T} of each pair in a closed loop, NaN where not known (docs/closed_loop_bias.md);
        the estimators that correct for it (MV) use it.
    **options
        Keyword options of the method (e.g. ``bias_reduction=True`` for "mv"), passed to
        :func:`~flightid.identification.registry.make_estimator`.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    InputError
        Inconsistent shapes, irregular times, or fewer usable pairs than unknowns.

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
    estimate = estimator.initial(theta0=theta0, P0=P0, q0=q0)
    if not (isinstance(first_pair, (int, np.integer)) and 0 <= first_pair < estimator.ell):
        raise InputError(f"`first_pair` is {first_pair!r}. Expected an integer from 0 to {estimator.ell - 1}.")
    if sample_times is None:
        row_sample, start_time = np.arange(N + 1), 0.0
    else:
        times = np.asarray(sample_times, dtype=float)
        if times.shape != (N + 1,):
            raise InputError(f"Dimensions of `sample_times` {times.shape} are inconsistent. Expected ({N + 1},).")
        row_sample, sample_time = sample_numbers(times, sample_time=sample_time)
        start_time = float(times[0])
    grid = _Grid(row_sample, y, u, pair_valid, input_noise_cross_covariance)
    ks = np.arange(first_pair, grid.n_pairs, estimator.ell)
    across_gap, refused = grid.across_gap[ks], ~grid.valid[ks] & ~grid.across_gap[ks]
    finite = np.all(np.isfinite(np.hstack([grid.y[ks], grid.u[ks], grid.y[ks + 1]])), axis=1)
    usable = int(np.sum(finite & ~across_gap & ~refused))
    if usable < structure.n_unknowns:
        missing = int(np.sum(~finite & ~across_gap & ~refused))
        raise InputError(f"{usable} usable pair(s) of {ks.size} scheduled ({missing} with a missing value, "
                         f"{int(across_gap.sum())} across gaps, {int(refused.sum())} refused); expected at least "
                         f"{structure.n_unknowns}, the number of unknowns")
    history = np.empty((ks.size, structure.n_unknowns))
    history_std = np.empty_like(history)
    absorbed = np.zeros(ks.size, dtype=bool)
    for i, k in enumerate(ks.tolist()):
        updates = estimate.updates
        if refused[i]:
            estimate = replace(estimate, skipped=estimate.skipped + 1)
        else:
            cross = grid.cross_covariance(k)
            estimate = estimator.update(estimate, y=grid.y[k], u=grid.u[k], y_next=grid.y[k + 1],
                                        input_noise_cross_covariance=cross)
        history[i] = estimate.q
        history_std[i] = np.sqrt(np.diagonal(estimate.P))
        absorbed[i] = estimate.updates > updates
    return IdentificationResult(theta=estimate.theta, P=estimate.P, history=history, estimate=estimate,
                                method=method, options=estimator.options, sample_index=ks, history_std=history_std,
                                absorbed=absorbed, sample_time=sample_time, start_time=start_time,
                                pairs_across_gaps=int(across_gap.sum()), pairs_refused=int(refused.sum()),
                                row_sample=row_sample)


class _Grid:
    """The record on its sample grid: rows at their samples, NaN where a sample is missing."""

    def __init__(self, row_sample: np.ndarray, y: np.ndarray, u: np.ndarray, pair_valid, cross) -> None:
        n_rows = row_sample.size
        self.n_pairs = int(row_sample[-1])
        self.y = np.full((self.n_pairs + 1, y.shape[1]), np.nan)
        self.y[row_sample] = y
        self.u = np.full((self.n_pairs, u.shape[1]), np.nan)
        self.u[row_sample[:-1]] = u
        present = np.zeros(self.n_pairs + 1, dtype=bool)
        present[row_sample] = True
        self.across_gap = ~(present[:-1] & present[1:])
        self.valid = np.ones(self.n_pairs, dtype=bool)
        if pair_valid is not None:
            pair_valid = np.asarray(pair_valid)
            if pair_valid.shape != (n_rows - 1,) or pair_valid.dtype != bool:
                raise InputError(f"`pair_valid` has shape {pair_valid.shape} and dtype {pair_valid.dtype}. "
                                 f"Expected booleans ({n_rows - 1},).")
            self.valid[row_sample[:-1]] = pair_valid
        self.cross = None
        if cross is not None:
            cross = np.asarray(cross, dtype=float)
            if cross.shape != (n_rows - 1, u.shape[1], y.shape[1]):
                raise InputError(f"Dimensions of `input_noise_cross_covariance` {cross.shape} are inconsistent. "
                                 f"Expected ({n_rows - 1}, {u.shape[1]}, {y.shape[1]}).")
            self.cross = np.full((self.n_pairs, *cross.shape[1:]), np.nan)
            self.cross[row_sample[:-1]] = cross

    def cross_covariance(self, k: int) -> np.ndarray | None:
        """E{u(k) eta(k)^T} of the pair from k, or None where none is known."""
        if self.cross is None or np.isnan(self.cross[k]).all():
            return None
        return self.cross[k]


def equation_error_bound(result: IdentificationResult, x, u, *, noise_std) -> tuple[np.ndarray, np.ndarray] | None:
    """The reachable model and the equation-error bound of the pairs ``result`` absorbed, from the
    true states (docs/method.md section 11, as the testbed scores a run).

    Parameters
    ----------
    result : IdentificationResult
    x : array_like (N+1, n)
        The true states at the rows of ``y``.
    u : array_like (N, m)
        The inputs as :func:`identify` was given them.
    noise_std : array_like (n,)

    Returns
    -------
    (reachable, bound_std) : ndarray (p,) each, or None when no absorbed pair has finite true states
        The noise-free least-squares fit of the pairs (NaN where they do not determine it) and
        sqrt(diag I^-1) of their Fisher information about it (inf while singular).
    """
    structure = result.estimate.structure
    x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
    starts = result.sample_index[result.absorbed]
    rows = np.searchsorted(result.row_sample, starts)
    phi, x_next = np.hstack([x[rows], u[rows]]), x[rows + 1]
    finite = np.all(np.isfinite(np.hstack([phi, x_next])), axis=1)
    if not finite.any():
        return None
    phi, x_next, starts = phi[finite], x_next[finite], starts[finite]
    reachable = reachable_fit(structure, phi, x_next)
    theta = structure.theta_from(np.where(np.isfinite(reachable), reachable, result.estimate.q))
    information = equation_error_information(structure, phi, starts, noise_var=np.asarray(noise_std, float) ** 2,
                                             A=theta[:, :structure.n_states])
    return reachable, bound_std(information[-1])
