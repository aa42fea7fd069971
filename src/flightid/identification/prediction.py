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

import numpy as np
import scipy.optimize

from flightid.compiled import jit
from flightid.errors import InputError
from flightid.identification.information import reachable_fit
from flightid.identification.structure import ParameterStructure, regressor

__all__ = ["equation_error_model", "one_step_nrmse", "output_error_model", "simulate_segments", "simulation_fit"]

#: A trajectory: true states (N+1, n) and the inputs (N, m) between them.
Trajectory = tuple[np.ndarray, np.ndarray]


def simulate_segments(A: np.ndarray, B: np.ndarray, x: np.ndarray, u: np.ndarray, *,
                      segment_samples: int) -> np.ndarray:
    """x_hat (N+1, n): the model simulated on ``u``, restarted from the true state every
    ``segment_samples``: x_hat(k) for k in (sL, (s+1)L] is segment s's prediction from x(sL)
    (x_hat(0) = x(0)); every segment at once."""
    if not (x.shape == (u.shape[0] + 1, A.shape[0]) and u.shape[1:] == (B.shape[1],)):
        raise InputError(f"simulate_segments: x {x.shape} and u {u.shape} are inconsistent; expected "
                         f"({u.shape[0] + 1}, {A.shape[0]}) and (N, {B.shape[1]})")
    return _restarted_simulation(np.ascontiguousarray(A, dtype=float), np.ascontiguousarray(B, dtype=float),
                                 np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(u, dtype=float),
                                 int(segment_samples))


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


def _predicted(x: np.ndarray, segment_samples: int) -> np.ndarray:
    """The samples a segment simulation predicts: every one but the first (segment s starts from the
    true x(sL) and predicts x(sL+1) .. x((s+1)L), the last of them the next segment's start)."""
    keep = np.ones(len(x), dtype=bool)
    keep[0] = False
    return keep


def simulation_fit(A: np.ndarray, B: np.ndarray, x: np.ndarray, u: np.ndarray, *,
                   segment_samples: int) -> np.ndarray:
    """Per-state fit % of the segment simulation (module docstring); NaN for a state that never moves."""
    x_hat = simulate_segments(A, B, x, u, segment_samples=segment_samples)
    keep = _predicted(x, segment_samples)
    scale = np.sqrt(np.mean(x[keep] ** 2, axis=0))
    error = np.sqrt(np.mean((x[keep] - x_hat[keep]) ** 2, axis=0))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(scale > 0, 100.0 * (1.0 - error / scale), np.nan)


def one_step_nrmse(A: np.ndarray, B: np.ndarray, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Per-state RMS one-step prediction error over the RMS state change (module docstring)."""
    error = x[1:] - (x[:-1] @ A.T + u @ B.T)
    step = np.sqrt(np.mean((x[1:] - x[:-1]) ** 2, axis=0))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(step > 0, np.sqrt(np.mean(error**2, axis=0)) / step, np.nan)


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
    kept = [_predicted(x, segment_samples) for x, _ in trajectories]
    scale = np.sqrt(np.mean(np.vstack([x[keep] for (x, _), keep in zip(trajectories, kept, strict=True)]) ** 2,
                            axis=0))
    scale = np.where(scale > 0, scale, 1.0)

    def residuals_and_jacobian(q):
        theta = structure.theta_from(q)
        residuals, jacobians = [], []
        for (x, u), keep in zip(trajectories, kept, strict=True):
            x_hat, sensitivity = _segments(theta[:, :n], theta[:, n:], x, u, segment_samples, structure=structure)
            residuals.append(((x_hat - x)[keep] / scale).ravel())
            jacobians.append((sensitivity[keep] / scale[:, None]).reshape(-1, structure.n_unknowns))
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
