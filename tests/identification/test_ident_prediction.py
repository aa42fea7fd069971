"""Simulation fit, one-step error and the best models of a structure, against analytic cases and
independent computations."""

import numpy as np
import pytest

from flightid.identification.prediction import (
    equation_error_model,
    one_step_nrmse,
    output_error_model,
    simulate_segments,
    simulation_fit,
)
from ident_model import simulate

N = 300
L = 50


def random_flight(theta, seed):
    """A flight of the model under random inputs (a second input history beside the fixture's)."""
    u = np.deg2rad(3.0) * np.random.default_rng([seed, 1]).standard_normal((N, 2))
    x = np.zeros((N + 1, 4))
    for k in range(N):
        x[k + 1] = theta[:, :4] @ x[k] + theta[:, 4:] @ u[k]
    return x, u


def loop_segments(A, B, x, u, L):
    """The segment simulation written as the plain restart loop (independent of the vectorised one)."""
    x_hat = x.copy()
    for k in range(1, len(x)):
        start = x[k - 1] if (k - 1) % L == 0 else x_hat[k - 1]
        x_hat[k] = A @ start + B @ u[k - 1]
    return x_hat


def test_segments_match_the_plain_loop(theta_true, flight):
    x, u = flight
    A, B = 0.9 * theta_true[:, :4], theta_true[:, 4:]
    for length in (1, 7, L, 299, 300, 1000):
        np.testing.assert_allclose(simulate_segments(A, B, x, u, segment_samples=length),
                                   loop_segments(A, B, x, u, length), rtol=1e-12, atol=1e-15)


def test_scores_are_the_rms_definitions_over_the_plain_loop(theta_true, flight):
    x, u = flight
    A, B = 0.9 * theta_true[:, :4], 1.1 * theta_true[:, 4:]
    for length in (1, 7, L, 1000):
        x_hat = loop_segments(A, B, x, u, length)
        fit = 100.0 * (1.0 - np.sqrt(np.mean((x[1:] - x_hat[1:]) ** 2, axis=0)) / np.sqrt(np.mean(x[1:] ** 2, axis=0)))
        np.testing.assert_allclose(simulation_fit(A, B, x, u, segment_samples=length), fit, rtol=1e-12)
    one_step = x[1:] - (x[:-1] @ A.T + u @ B.T)
    nrmse = np.sqrt(np.mean(one_step**2, axis=0)) / np.sqrt(np.mean((x[1:] - x[:-1]) ** 2, axis=0))
    np.testing.assert_allclose(one_step_nrmse(A, B, x, u), nrmse, rtol=1e-12)


def test_the_true_model_fits_perfectly(theta_true, flight):
    x, u = flight
    A, B = theta_true[:, :4], theta_true[:, 4:]
    np.testing.assert_allclose(simulation_fit(A, B, x, u, segment_samples=L), 100.0, atol=1e-9)
    np.testing.assert_allclose(one_step_nrmse(A, B, x, u), 0.0, atol=1e-9)


def test_predicting_trim_scores_zero_and_a_still_state_has_no_fit(theta_true, flight):
    x, u = flight
    zero = np.zeros((4, 4)), np.zeros((4, 2))
    np.testing.assert_allclose(simulation_fit(*zero, x, u, segment_samples=L), 0.0, atol=1e-9)
    # one-step: predicting x(k+1) = 0 errs by x(k+1) itself
    step = np.sqrt(np.mean((x[1:] - x[:-1]) ** 2, axis=0))
    np.testing.assert_allclose(one_step_nrmse(*zero, x, u), np.sqrt(np.mean(x[1:] ** 2, axis=0)) / step)
    still = x.copy()
    still[:, 3] = 0.0
    assert np.isnan(simulation_fit(*zero, still, u, segment_samples=L)[3])


def test_a_wrong_model_fits_worse_the_further_it_is(theta_true, flight):
    x, u = flight
    fits = [simulation_fit(f * theta_true[:, :4], theta_true[:, 4:], x, u, segment_samples=L) for f in (1.0, 0.95, 0.8)]
    assert np.all(fits[0] > fits[1]) and np.all(fits[1] > fits[2])


def test_the_equation_error_model_is_least_squares(theta_true, fc2):
    rng = np.random.default_rng(3)
    x, u = random_flight(theta_true, 1)
    noisy = x + 0.01 * rng.standard_normal(x.shape)
    theta = equation_error_model(fc2, [(noisy, u)])
    phi, target = np.hstack([noisy[:-1], u]), noisy[1:]
    for row in (0, 2):
        np.testing.assert_allclose(theta[row], np.linalg.lstsq(phi, target[:, row], rcond=None)[0], rtol=1e-9)
    np.testing.assert_array_equal(theta[[1, 3]], theta_true[[1, 3]])      # the known rows stay


def test_undetermined_unknowns_take_the_fallback(theta_true, fc2):
    x, u = simulate(theta_true, N)
    u = u * 0.0                                                            # no input: its columns undetermined
    x = np.zeros_like(x)
    assert np.isnan(equation_error_model(fc2, [(x, u)])[0]).all()
    np.testing.assert_array_equal(equation_error_model(fc2, [(x, u)], fallback=theta_true), theta_true)


def test_output_error_recovers_the_truth_from_a_wrong_start(theta_true, fc2, flight):
    start = fc2.theta_from(0.7 * fc2.unknowns(theta_true))
    theta = output_error_model(fc2, [flight], segment_samples=L, start=start)
    np.testing.assert_allclose(theta, theta_true, rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("seed", [0, 1])
def test_output_error_minimises_the_scaled_simulation_error(theta_true, fc2, seed):
    rng = np.random.default_rng(seed)
    x, u = random_flight(theta_true, seed)
    noisy = x + 0.02 * rng.standard_normal(x.shape)
    criterion = []
    for theta in (equation_error_model(fc2, [(noisy, u)]),
                  output_error_model(fc2, [(noisy, u)], segment_samples=L)):
        x_hat = simulate_segments(theta[:, :4], theta[:, 4:], noisy, u, segment_samples=L)
        keep = np.arange(len(noisy)) > 0
        criterion.append(np.sum(np.mean((noisy[keep] - x_hat[keep]) ** 2, axis=0) / np.mean(noisy[keep] ** 2, axis=0)))
    assert criterion[1] <= criterion[0] * (1 + 1e-9)
