"""The single-run loop's compiled kernels, applied run by run inside one compiled call.

Each function here takes the runs of a batch stacked on a leading axis and calls, for every run
whose ``live`` flag is set, the very kernel the single-run loop calls for one run, so that each
run's figures are that loop's to the bit. One call serves the whole batch: the Python cost of a
stage is paid once per sample, not once per run.
"""

from __future__ import annotations

from flightid.compiled import all_finite, is_positive_definite, jit
from flightid.control.model_following import DESIGNED, _control_law, _design_kernel
from flightid.identification.kernels import _mv_step
from flightid.identification.state_filter import _filter_step
from flightid.identification.structure import _fill_theta_blocks
from flightid.testbed.loop import feedback_noise_covariance

#: ``status`` of :func:`mv_runs`: updated, the pair skipped (not finite), the update failed.
UPDATED, SKIPPED, FAILED = 1, 2, 0


@jit
def filter_runs(x, P, A, B, u, y, Q, R, gate, live, x_out, P_out, K_out, outcome):
    """The state filter's step (24) of every live run, each with its own ``gate[r]``:
    ``outcome[r]`` as the single run's."""
    for r in range(x.shape[0]):
        if live[r]:
            outcome[r] = _filter_step(x[r], P[r], A[r], B[r], u[r], y[r], Q, R, gate[r], x_out[r], P_out[r],
                                      K_out[r])


@jit
def control_runs(F_x, F_u, K, x_plant, x_model, u_model, excitation, limits, live, law, saturated):
    """The control law of every live run into ``law`` (R, 4, m) and ``saturated`` (R, m)."""
    for r in range(F_x.shape[0]):
        if live[r]:
            _control_law(F_x[r], F_u[r], K[r], x_plant[r], x_model, u_model, excitation, limits, law[r], saturated[r])


@jit
def design_runs(A, B, A_m, B_m, Q, R, condition_limit, tolerance, max_iterations, live, F_x, F_u, K, designed):
    """The gains of every live run whose design succeeds, into F_x, F_u, K; ``designed[r]`` says
    which did (the others keep theirs, for the caller to decide as the single run does)."""
    for r in range(A.shape[0]):
        designed[r] = False
        if live[r]:
            outcome, _, F_x_r, F_u_r, K_r = _design_kernel(A[r], B[r], A_m, B_m, Q, R, condition_limit, tolerance,
                                                           max_iterations)
            if outcome == DESIGNED:
                F_x[r], F_u[r], K[r] = F_x_r, F_u_r, K_r
                designed[r] = True


@jit
def cross_runs(K, Ks, noise_var, ignored, live, out):
    """E{u eta^T} = -K Ks R of every live run into ``out`` (R, m, n)."""
    for r in range(K.shape[0]):
        if live[r]:
            out[r] = feedback_noise_covariance(K[r], Ks[r], noise_var, ignored[r])


@jit
def mv_runs(q, P, phi, y_next, cross, T0, theta_known, rows, cols, n, noise_var, coupling, Q, use_Q, bias_reduction,
            use_cross, live, q_out, P_out, nu_out, nis, status):
    """The MV update (``_mv_step``) of every live run: ``status[r]`` UPDATED, SKIPPED (a pair
    with a NaN or Inf, q and P kept) or FAILED (S or R_omega not positive definite, or a
    non-finite or indefinite result: the single run's estimator fault)."""
    for r in range(q.shape[0]):
        if not live[r]:
            continue
        if not all_finite(phi[r], y_next[r]):
            status[r] = SKIPPED
            continue
        ok, nis[r] = _mv_step(q[r], P[r], phi[r], y_next[r], cross[r], T0, theta_known, rows, cols, n, noise_var,
                              coupling, Q, use_Q, bias_reduction, use_cross, False, q_out[r], P_out[r], nu_out[r])
        status[r] = UPDATED if ok and all_finite(q_out[r], P_out[r]) and is_positive_definite(P_out[r]) else FAILED


@jit
def positive_definite_runs(P, live, out):
    """Whether each live run's P has a Cholesky factor."""
    for r in range(P.shape[0]):
        out[r] = (not live[r]) or is_positive_definite(P[r])


@jit
def blocks_runs(theta_known, rows, cols, q, which, theta, A, B):
    """theta, A and B of the runs ``which`` from their q (:func:`~flightid.identification.structure.theta_blocks`)."""
    for r in range(q.shape[0]):
        if which[r]:
            _fill_theta_blocks(theta_known, rows, cols, q[r], theta[r], A[r], B[r])
