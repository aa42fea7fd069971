"""What a linear model predicts: simulation fit and one-step error on recorded trajectories, and
the best model of a structure by either criterion.

A model x(k+1) = A x(k) + B u(k) (eq. 1) is a claim about the aircraft; it is tested on data the
identifier has not seen, as flight-test identification does with separate validation manoeuvres.
Each trajectory is the true state x (N+1, n) and the input u (N, m) in the form the identifier
models.

- **Simulation fit** (:func:`simulation_fit`): the model is simulated on u in segments of
  ``segment_samples``, each restarted from the true state, and per state

      fit_i = 100 (1 - RMS(x_i - xh_i) / RMS(x_i))

  over the predicted samples (each segment predicts the ``segment_samples`` after its start).
  100 is perfect, 0 no better than predicting that the aircraft stays at trim, negative worse.
  Restarting keeps an unstable mode (the spiral) from deciding the score; a segment spans several
  periods of the oscillatory modes.
- **One-step NRMSE** (:func:`one_step_nrmse`): RMS of x_i(k+1) - [A x(k) + B u(k)]_i over the RMS
  of x_i(k+1) - x_i(k), the equation-error criterion. A model can win on it and lose on the fit.
- **The best models of a structure** (the same entries unknown, the rest fixed): the
  equation-error one (:func:`equation_error_model`, least squares on the one-step pairs) and the
  output-error one (:func:`output_error_model`, least squares of the segment simulation errors,
  each state's scaled by its RMS, from the equation-error one). Fitted on a training flight they
  are what an identifier could reach from its data; on the validation flights themselves, what
  the model class allows.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from flightid.compiled import jit
from flightid.errors import InputError
from flightid.identification.information import reachable_fit
from flightid.identification.structure import ParameterStructure, regressor

__all__ = ["equation_error_model", "one_step_nrmse", "output_error_model", "prediction_scores", "simulate_segments",
           "simulation_fit", "Trajectories"]

#: A trajectory: true states (N+1, n) and the inputs (N, m) between them.
Trajectory = tuple[np.ndarray, np.ndarray]


def simulate_segments(A: np.ndarray, B: np.ndarray, x: np.ndarray, u: np.ndarray, *,
                      segment_samples: int) -> np.ndarray:
    """x_hat (N+1, n): the model simulated on ``u``, restarted from the true state every
    ``segment_samples``: x_hat(k) for k in (sL, (s+1)L] is segment s's prediction from x(sL)
    (x_hat(0) = x(0)); every segment at once."""
    _check_trajectory("simulate_segments", A, B, x, u)
    return _restarted_simulation(np.ascontiguousarray(A, dtype=float), np.ascontiguousarray(B, dtype=float),
                                 np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(u, dtype=float),
                                 int(segment_samples))


def _check_trajectory(where: str, A, B, x, u) -> None:
    """Raise InputError unless x is (N+1, n) and u (N, m) for the model A (n, n), B (n, m)."""
    if not (x.shape == (u.shape[0] + 1, A.shape[0]) and u.shape[1:] == (B.shape[1],)):
        raise InputError(f"{where}: x {x.shape} and u {u.shape} are inconsistent; expected "
                         f"({u.shape[0] + 1}, {A.shape[0]}) and (N, {B.shape[1]})")


@jit
def _restarted_simulation(A, B, x, u, L):
    """:func:`simulate_segments` as one loop over the samples (scoring a run's checkpoints calls
    it some forty times; as numpy steps over the segments it cost a campaign run 10 to 20 %)."""
    N, n, m = u.shape[0], A.shape[0], B.shape[1]
    out = np.empty((N + 1, n))
    for i in range(n):
        out[0, i] = x[0, i]
    for k in range(N):
        start = x[k] if k % L == 0 else out[k]            # a segment restarts from the true state
        for i in range(n):
            total = 0.0
            for j in range(n):
                total += A[i, j] * start[j]
            for j in range(m):
                total += B[i, j] * u[k, j]
            out[k + 1, i] = total
    return out


def _segments(A, B, x, u, L, *, structure):
    """The segment simulation with its sensitivities d x_hat / d q (N+1, n, p) for the output-error
    fit: s(j+1) = A s(j) + C(x_hat(j), u(j)), zero at every restart."""
    N, n = len(u), A.shape[0]
    S = -(-N // L)                                        # segments
    u_padded = np.zeros((S * L, u.shape[1]))
    u_padded[:N] = u
    u_segments = u_padded.reshape(S, L, -1)
    x_hat = np.empty((S, L + 1, n))
    x_hat[:, 0] = x[0:S * L:L]
    sensitivity = np.zeros((S, L + 1, n, structure.n_unknowns))
    for j in range(L):
        C = regressor(structure, np.concatenate([x_hat[:, j], u_segments[:, j]], axis=1))    # (S, n, p)
        sensitivity[:, j + 1] = A @ sensitivity[:, j] + C
        x_hat[:, j + 1] = x_hat[:, j] @ A.T + u_segments[:, j] @ B.T
    out = np.empty((N + 1, n))
    out[0] = x[0]
    out[1:] = x_hat[:, 1:].reshape(S * L, n)[:N]
    sens = np.zeros((N + 1, n, structure.n_unknowns))
    sens[1:] = sensitivity[:, 1:].reshape(S * L, n, -1)[:N]
    return out, sens


def simulation_fit(A: np.ndarray, B: np.ndarray, x: np.ndarray, u: np.ndarray, *,
                   segment_samples: int) -> np.ndarray:
    """Per-state fit % of the segment simulation (module docstring); NaN for a state that never moves."""
    return prediction_scores(A, B, x, u, segment_samples=segment_samples)[0]


def one_step_nrmse(A: np.ndarray, B: np.ndarray, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Per-state RMS one-step prediction error over the RMS state change (module docstring)."""
    return prediction_scores(A, B, x, u, segment_samples=1)[1]


def prediction_scores(A: np.ndarray, B: np.ndarray, x: np.ndarray, u: np.ndarray, *,
                      segment_samples: int) -> tuple[np.ndarray, np.ndarray]:
    """(:func:`simulation_fit`, :func:`one_step_nrmse`) of one trajectory, in one pass over it."""
    _check_trajectory("prediction_scores", A, B, x, u)
    fit, nrmse = Trajectories.of([(x, u)]).scores(np.hstack([A, B])[None], segment_samples=segment_samples)
    return fit[0, 0], nrmse[0, 0]


@dataclass(frozen=True, eq=False)
class Trajectories:
    """Trajectories end to end, so that many models are scored on all of them in one compiled pass.

    Attributes
    ----------
    x : ndarray (sum of N_f + 1, n)
        The true states of each trajectory f in turn.
    u : ndarray (sum of N_f, m)
        Their inputs.
    x_starts, u_starts : ndarray of int (F + 1,)
        Where trajectory f begins in ``x`` and ``u`` (the last entries: the totals).
    """

    x: np.ndarray
    u: np.ndarray
    x_starts: np.ndarray
    u_starts: np.ndarray

    @classmethod
    def of(cls, trajectories: Sequence[Trajectory]) -> Trajectories:
        lengths = np.array([len(u) for _, u in trajectories], dtype=np.int64)
        return cls(x=np.ascontiguousarray(np.vstack([x for x, _ in trajectories]), dtype=float),
                   u=np.ascontiguousarray(np.vstack([u for _, u in trajectories]), dtype=float),
                   x_starts=np.concatenate([[0], np.cumsum(lengths + 1)]),
                   u_starts=np.concatenate([[0], np.cumsum(lengths)]))

    def scores(self, thetas: np.ndarray, *, segment_samples: int) -> tuple[np.ndarray, np.ndarray]:
        """Simulation fit % and one-step NRMSE (M, F, n) of each model [A B] of ``thetas`` (M, n, n+m)
        on each trajectory (module docstring); NaN for a state that never moves."""
        thetas = np.ascontiguousarray(thetas, dtype=float)
        shape = (len(thetas), len(self.x_starts) - 1, self.x.shape[1])
        fit, nrmse = np.empty(shape), np.empty(shape)
        _scores(thetas, self.x, self.u, self.x_starts, self.u_starts, int(segment_samples), fit, nrmse)
        return fit, nrmse


@jit
def _scores(thetas, x, u, x_starts, u_starts, L, fit, nrmse):
    """The sums behind both scores, sample by sample (scoring a campaign run's checkpoints takes
    some forty trajectories; as numpy means over them it was most of the run's cost)."""
    n, m = x.shape[1], u.shape[1]
    state, simulated, one_step, change = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    x_hat, x_next = np.empty(n), np.empty(n)
    for t in range(thetas.shape[0]):
        theta = thetas[t]
        for f in range(len(x_starts) - 1):
            x0, u0, N = x_starts[f], u_starts[f], u_starts[f + 1] - u_starts[f]
            state[:], simulated[:], one_step[:], change[:] = 0.0, 0.0, 0.0, 0.0
            for k in range(N):
                if k % L == 0:                                  # a segment restarts from the true state
                    x_hat[:] = x[x0 + k]
                for i in range(n):
                    total, from_true = 0.0, 0.0
                    for j in range(n):
                        total += theta[i, j] * x_hat[j]
                        from_true += theta[i, j] * x[x0 + k, j]
                    for j in range(m):
                        total += theta[i, n + j] * u[u0 + k, j]
                        from_true += theta[i, n + j] * u[u0 + k, j]
                    x_next[i] = total
                    actual = x[x0 + k + 1, i]
                    state[i] += actual**2
                    simulated[i] += (actual - total) ** 2
                    one_step[i] += (actual - from_true) ** 2
                    change[i] += (actual - x[x0 + k, i]) ** 2
                x_hat[:] = x_next
            for i in range(n):
                fit[t, f, i] = 100.0 * (1.0 - np.sqrt(simulated[i] / N) / np.sqrt(state[i] / N)) \
                    if state[i] > 0 else np.nan
                nrmse[t, f, i] = np.sqrt(one_step[i] / N) / np.sqrt(change[i] / N) if change[i] > 0 else np.nan


def equation_error_model(structure: ParameterStructure, trajectories: Sequence[Trajectory], *,
                         fallback: np.ndarray | None = None) -> np.ndarray:
    """The least-squares one-step model [A B] (n, n+m) of the structure on the trajectories, its
    known entries kept; an unknown the data do not determine is taken from ``fallback`` (n, n+m),
    or NaN without one."""
    phi = np.vstack([np.hstack([x[:-1], u]) for x, u in trajectories])
    x_next = np.vstack([x[1:] for x, _ in trajectories])
    q = reachable_fit(structure, phi, x_next)
    if fallback is not None:
        q = np.where(np.isfinite(q), q, structure.unknowns(fallback))
    return structure.theta_from(q)


def output_error_model(structure: ParameterStructure, trajectories: Sequence[Trajectory], *, segment_samples: int,
                       start: np.ndarray | None = None) -> np.ndarray:
    """The [A B] (n, n+m) of the structure whose segment simulations fit the trajectories best:
    least squares of (x_i - x_hat_i) / RMS(x_i) over every predicted sample and state, from
    ``start`` (default: :func:`equation_error_model`), with the sensitivities as Jacobian."""
    start = equation_error_model(structure, trajectories) if start is None else np.asarray(start, dtype=float)
    n = structure.n_states
    scale = np.sqrt(np.mean(np.vstack([x[1:] for x, _ in trajectories]) ** 2, axis=0))   # the predicted samples
    scale = np.where(scale > 0, scale, 1.0)

    def residuals_and_jacobian(q):
        theta = structure.theta_from(q)
        residuals, jacobians = [], []
        for x, u in trajectories:
            x_hat, sensitivity = _segments(theta[:, :n], theta[:, n:], x, u, segment_samples, structure=structure)
            residuals.append(((x_hat - x)[1:] / scale).ravel())
            jacobians.append((sensitivity[1:] / scale[:, None]).reshape(-1, structure.n_unknowns))
        return np.concatenate(residuals), np.vstack(jacobians)

    cache = {}

    def evaluated(q):
        key = q.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = residuals_and_jacobian(q)
        return cache[key]

    solution = scipy.optimize.least_squares(lambda q: evaluated(q)[0], structure.unknowns(start),
                                            jac=lambda q: evaluated(q)[1], method="lm", x_scale="jac")
    return structure.theta_from(solution.x)
