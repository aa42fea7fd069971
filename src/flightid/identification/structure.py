"""Which entries of Theta = [A B] are identified: the parameter structure of docs/method.md section 2.

The plant is x(k+1) = A x(k) + B u(k), y(k) = x(k) + eta(k) (paper eqs. 1, 2). Theta = [A B] is
``(n, n+m)``. A boolean mask marks the unknown entries; q is the vector of unknown entries in
row-major order of the mask, s the known ones. With the regressor built from the *measured*
state, phi(k) = [y(k); u(k)], the paper writes (eqs. 3, 7, 8)

    z(k) = y(k+1) - D(y(k), u(k)) s         (pseudo-measurement, eq. 7)
    C(k) = C(y(k), u(k))                    (row i holds phi(k) in the columns of row i's unknowns)
    z(k) = C(k) q + e(k),  e(k) = eta(k+1) - A eta(k)   (docs/method.md section 2)

:class:`ParameterStructure` precomputes index arrays from the mask so that C, z and the noise
moments are built with a handful of vectorised numpy operations (no Python loop over entries).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flightid.arrays import as_array, check_shape
from flightid.compiled import jit
from flightid.errors import InputError

__all__ = ["ParameterStructure", "check_shape", "as_array"]


@dataclass(frozen=True, eq=False)
class ParameterStructure:
    """Unknown and known entries of Theta = [A B] (paper section 3, docs/method.md section 2).

    Parameters
    ----------
    mask : array_like of bool, shape (n, n+m)
        True where the entry of [A B] is unknown (identified).
    theta : array_like, shape (n, n+m)
        Values of the known entries; the values at unknown entries are ignored (stored as 0).
    state_names, input_names : sequence of str, optional
        Names of the n states and m inputs (default ``x1..xn``, ``u1..um``).

    Attributes
    ----------
    n_states, n_inputs, n_unknowns : int
        n, m and p (number of True entries of the mask).
    names : tuple of str
        Parameter names ``a11 .. b32``, 1-based as in the paper, in row-major order of the mask.
    rows, cols : ndarray of int, shape (p,)
        Row and column of Theta of each unknown (0-based).

    Examples
    --------
    >>> import numpy as np
    >>> s = ParameterStructure(mask=np.array([[True, False, True]]), theta=np.array([[0., 2., 0.]]))
    >>> s.names
    ('a11', 'b12')
    >>> s.theta_from(np.array([0.5, 3.0]))
    array([[0.5, 2. , 3. ]])
    """

    mask: np.ndarray
    theta: np.ndarray
    state_names: tuple[str, ...] | None = None
    input_names: tuple[str, ...] | None = None
    # Precomputed index arrays (filled in __post_init__).
    rows: np.ndarray = field(init=False, repr=False)
    cols: np.ndarray = field(init=False, repr=False)
    row_onehot: np.ndarray = field(init=False, repr=False)
    theta_known: np.ndarray = field(init=False, repr=False)
    is_state_col: np.ndarray = field(init=False, repr=False)
    same_state_col: np.ndarray = field(init=False, repr=False)
    state_flat: np.ndarray = field(init=False, repr=False)
    own_flat: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        mask = np.asarray(self.mask)
        if mask.ndim != 2 or mask.shape[1] < mask.shape[0] or mask.shape[0] < 1:
            raise InputError(
                f"Dimensions of `mask` {tuple(mask.shape)} are inconsistent. Expected (n, n+m) with n >= 1."
            )
        if mask.dtype != bool:
            if not np.all(np.isin(mask, (0, 1))):
                raise InputError("`mask` must be boolean (True = unknown entry of [A B]).")
            mask = mask.astype(bool)
        n, nm = mask.shape
        m = nm - n
        theta = as_array(self.theta, "theta", (n, nm))
        theta_known = np.where(mask, 0.0, theta)
        if not np.all(np.isfinite(theta_known)):
            raise InputError("`theta` has non-finite known entries; expected finite values.")
        state_names = tuple(self.state_names) if self.state_names is not None else tuple(
            f"x{i + 1}" for i in range(n))
        input_names = tuple(self.input_names) if self.input_names is not None else tuple(
            f"u{j + 1}" for j in range(m))
        if len(state_names) != n:
            raise InputError(f"`state_names` has {len(state_names)} names. Expected {n}.")
        if len(input_names) != m:
            raise InputError(f"`input_names` has {len(input_names)} names. Expected {m}.")
        rows, cols = np.nonzero(mask)  # row-major order, as numpy boolean indexing
        p = rows.size
        onehot = np.zeros((n, p))
        onehot[rows, np.arange(p)] = 1.0
        is_state = cols < n
        same = (cols[:, None] == cols[None, :]) & is_state[:, None] & is_state[None, :]
        for name, value in (
            ("mask", mask), ("theta", theta_known), ("state_names", state_names),
            ("input_names", input_names), ("rows", rows), ("cols", cols), ("row_onehot", onehot),
            ("theta_known", theta_known), ("is_state_col", is_state), ("same_state_col", same),
            ("state_flat", rows[is_state] * n + cols[is_state]),
            ("own_flat", rows * n + np.minimum(cols, n - 1)),
        ):
            if isinstance(value, np.ndarray):
                value.flags.writeable = False
            object.__setattr__(self, name, value)

    # ------------------------------------------------------------------ sizes and names
    @property
    def n_states(self) -> int:
        return self.mask.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.mask.shape[1] - self.mask.shape[0]

    @property
    def n_unknowns(self) -> int:
        return int(self.rows.size)

    @property
    def names(self) -> tuple[str, ...]:
        n = self.n_states
        return tuple(
            f"a{i + 1}{j + 1}" if j < n else f"b{i + 1}{j - n + 1}"
            for i, j in zip(self.rows.tolist(), self.cols.tolist(), strict=True)
        )

    @property
    def rows_with_unknowns(self) -> np.ndarray:
        """Indices of the rows of Theta that hold at least one unknown."""
        return np.flatnonzero(self.mask.any(axis=1))

    # ------------------------------------------------------------------ conversions
    def unknowns(self, theta) -> np.ndarray:
        """The unknown entries q (p,) of a full ``theta`` (n, n+m), row-major order of the mask."""
        theta = as_array(theta, "theta", self.mask.shape)
        return theta[self.mask]

    def theta_from(self, q) -> np.ndarray:
        """The full [A B] (n, n+m): the known entries, with q (p,) in the unknown ones."""
        q = as_array(q, "q", (self.n_unknowns,))
        return theta_from(self, q)

    def split(self, theta) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of a full ``theta`` (n, n+m)."""
        theta = as_array(theta, "theta", self.mask.shape)
        n = self.n_states
        return theta[:, :n].copy(), theta[:, n:].copy()

    # ------------------------------------------------------------------ presets
    @classmethod
    def fc2(cls, theta, *, state_names=("p", "r", "beta", "phi"), input_names=("aileron", "rudder"),
            unknown_rows=(0, 2)) -> ParameterStructure:
        """The paper's FC2 structure (section 8.2): rows p and beta of A and B unknown.

        The 12 unknowns are a11..a14, b11, b12, a31..a34, b31, b32; the r and phi rows are known
        and taken from ``theta`` (4, 6). ``unknown_rows`` (0-based) changes which rows are unknown.
        """
        theta = as_array(theta, "theta", (4, 6))
        mask = np.zeros((4, 6), dtype=bool)
        mask[list(unknown_rows), :] = True
        return cls(mask=mask, theta=theta, state_names=state_names, input_names=input_names)

    @classmethod
    def rows_unknown(cls, theta, rows, *, state_names=None, input_names=None) -> ParameterStructure:
        """A structure in which the whole of each listed row (0-based) of [A B] is unknown."""
        theta = np.asarray(theta, dtype=float)
        if theta.ndim != 2:
            raise InputError(f"Dimensions of `theta` {theta.shape} are inconsistent. Expected (n, n+m).")
        mask = np.zeros(theta.shape, dtype=bool)
        for row in rows:
            if not 0 <= int(row) < theta.shape[0]:
                raise InputError(f"Unknown row {row} is out of range 0..{theta.shape[0] - 1}.")
            mask[int(row), :] = True
        return cls(mask=mask, theta=theta, state_names=state_names, input_names=input_names)


# ---------------------------------------------------------------------- small pure kernels
# Each works on one sample; the operations broadcast over leading axes where noted, so a caller
# may batch runs by stacking q (R, p), phi (R, n+m) etc.

def theta_from(structure: ParameterStructure, q: np.ndarray) -> np.ndarray:
    """Full [A B]: known entries plus q in the unknown ones (q may be (..., p))."""
    if q.ndim == 1:
        return theta_blocks(structure.theta_known, structure.rows, structure.cols, q, structure.n_states)[0]
    theta = np.broadcast_to(structure.theta_known, q.shape[:-1] + structure.mask.shape).copy()
    theta[..., structure.rows, structure.cols] = q
    return theta


def theta_blocks(theta_known, rows, cols, q, n_states):
    """(theta, A, B) for one q (p,), as fresh contiguous arrays filled in one compiled call."""
    n, width = theta_known.shape
    theta, A, B = np.empty((n, width)), np.empty((n, n_states)), np.empty((n, width - n_states))
    _fill_theta_blocks(theta_known, rows, cols, q, theta, A, B)
    return theta, A, B


@jit
def _fill_theta_blocks(theta_known, rows, cols, q, theta, A, B):
    """theta = theta_known with q in its unknown entries, A and B its two blocks (into the
    caller's arrays: handing back new ones from a compiled call costs more than filling them)."""
    n, n_states = A.shape
    for i in range(n):
        for j in range(theta.shape[1]):
            theta[i, j] = theta_known[i, j]
    for k in range(q.shape[0]):
        theta[rows[k], cols[k]] = q[k]
    for i in range(n):
        for j in range(n_states):
            A[i, j] = theta[i, j]
        for j in range(B.shape[1]):
            B[i, j] = theta[i, n_states + j]


def state_matrix(structure: ParameterStructure, q: np.ndarray) -> np.ndarray:
    """The full A (n, n): known entries plus the state-column unknowns of q (q may be (..., p))."""
    s = structure
    n = s.n_states
    if q.ndim == 1:
        A = s.theta_known[:, :n].copy()
        A.flat[s.state_flat] = q[s.is_state_col]
        return A
    return theta_from(s, q)[..., :n]


def regression_terms(structure: ParameterStructure, phi: np.ndarray, y_next: np.ndarray):
    """(C, z) of the regression z = C q + e for one pair or a stack of pairs (docs/method.md section 2).

    C(y(k), u(k)) (..., n, p) and z(k) = y(k+1) - D(y(k), u(k)) s (..., n), eqs. (3), (7), (8):
    the one place the estimators' regression is built. A single pair takes one compiled call.
    """
    if phi.ndim == 1:
        return _regression_terms(structure.theta_known, structure.rows, structure.cols, phi, y_next)
    return regressor(structure, phi), pseudo_measurement(structure, phi, y_next)


@jit
def pseudo_measurement_entry(theta_known, i, phi, y_next_i):
    """z_i(k) = y_i(k+1) - (D(y(k), u(k)) s)_i (eq. 7) as a loop: the compiled steps' one form of it."""
    total = y_next_i
    for j in range(phi.shape[0]):
        total -= theta_known[i, j] * phi[j]
    return total


@jit
def _regression_terms(theta_known, rows, cols, phi, y_next):
    n = theta_known.shape[0]
    C, z = np.zeros((n, rows.shape[0])), np.empty(n)
    for i in range(n):
        z[i] = pseudo_measurement_entry(theta_known, i, phi, y_next[i])
    for k in range(rows.shape[0]):
        C[rows[k], k] = phi[cols[k]]
    return C, z


def regressor(structure: ParameterStructure, phi: np.ndarray) -> np.ndarray:
    """C(y, u) (n, p): row rows[j] of column j holds phi[cols[j]] (paper eq. 3, 8)."""
    # C = E_r * phi[cols]: E_r is the one-hot (n, p) map from unknown to its row.
    return structure.row_onehot * phi[..., None, structure.cols]


def pseudo_measurement(structure: ParameterStructure, phi: np.ndarray, y_next: np.ndarray) -> np.ndarray:
    """z(k) = y(k+1) - D(y(k), u(k)) s  (eq. 7): subtract the known part of Theta phi."""
    return y_next - np.matvec(structure.theta_known, phi)
