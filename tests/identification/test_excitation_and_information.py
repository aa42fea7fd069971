"""Designed inputs (excitation.py) and what the data allow (information.py)."""

import numpy as np
import pytest

from flightid.identification.excitation import designed_input, orthogonal_multisine, relative_peak_factor
from flightid.identification.information import (
    bound_std,
    equation_error_information,
    filter_error_information,
    reachable_fit,
)
from flightid.identification.structure import regressor
from ident_model import SIGMA

DT, PERIOD = 0.2, 20.0
T = np.arange(round(PERIOD / DT)) * DT                     # one window, as the surfaces hold it


def test_the_multisine_is_orthogonal_in_band_and_peaks_where_asked():
    signal = orthogonal_multisine(peak_amplitudes=[3.0, 15.0], period_s=PERIOD, band_hz=(0.1, 1.2),
                                  sample_time_s=DT)
    u = signal(T)
    np.testing.assert_allclose(np.max(np.abs(u), axis=0), [3.0, 15.0], rtol=1e-12)
    # harmonics dealt out: no frequency shared, all in the band, the inputs orthogonal over a window
    f_aileron, f_rudder = signal.frequencies_hz(0), signal.frequencies_hz(1)
    assert not set(f_aileron) & set(f_rudder)
    assert all(0.1 - 1e-9 <= f <= 1.2 + 1e-9 for f in np.concatenate([f_aileron, f_rudder]))
    assert abs(u[:, 0] @ u[:, 1]) < 1e-9 * np.linalg.norm(u[:, 0]) * np.linalg.norm(u[:, 1])
    np.testing.assert_allclose(signal(T + PERIOD), u, atol=1e-9)      # periodic


def test_the_phases_are_better_than_schroeders():
    signal = orthogonal_multisine(peak_amplitudes=[1.0, 1.0], period_s=PERIOD, band_hz=(0.1, 1.2),
                                  sample_time_s=DT)
    for j, k in enumerate(signal.harmonics):
        M = len(k)
        schroeder = np.sin(2 * np.pi * np.outer(T, k) / PERIOD - np.pi * np.arange(1, M + 1) * np.arange(M) / M)
        assert signal.peak_factors(DT)[j] < relative_peak_factor(schroeder.sum(axis=1))
        assert signal.peak_factors(DT)[j] < 1.6


def test_designed_inputs_keep_to_their_window_and_pattern():
    t = np.arange(0, 120, DT)
    common = {"times_s": t, "peak_amplitudes": [2.0, 5.0], "period_s": PERIOD, "band_hz": (0.1, 1.2),
              "sample_time_s": DT}
    assert not designed_input("none", **common).any()
    windowed = designed_input("multisine", start_s=10.0, end_s=50.0, **common)
    assert not windowed[(t < 10 - 1e-9) | (t >= 50 - 1e-9)].any() and windowed[(t >= 10) & (t < 50)].any()
    doublet = designed_input("doublet", **common)
    first = doublet[t < PERIOD]
    assert not first[:, 1].any() and set(np.unique(first[:, 0])) == {-2.0, 0.0, 2.0}
    assert doublet[(t >= PERIOD) & (t < 2 * PERIOD), 1].any()           # the rudder's turn
    pulses = designed_input("3211", **common)[t < PERIOD, 0]
    changes = pulses[np.flatnonzero(np.diff(pulses)) + 1]
    np.testing.assert_array_equal(np.sign(changes[:4]), [-1, 1, -1, 0])  # +3 units, -2, +1, -1, then off


def test_the_reachable_model_of_noise_free_linear_data_is_the_truth(fc2, theta_true, flight):
    x, u = flight
    phi = np.hstack([x[:-1], u])
    np.testing.assert_allclose(reachable_fit(fc2, phi, x[1:]), fc2.unknowns(theta_true), rtol=0, atol=1e-10)
    assert np.all(np.isnan(reachable_fit(fc2, phi[:2], x[1:3])))       # two pairs determine no row


def test_the_equation_error_information_is_that_of_the_pairs_noise():
    # Build the equation errors e(k) = eta(k+1) - A eta(k) of the pairs as a linear map of the
    # measurement noise, and the information C^T Cov(e)^-1 C by brute force: the block recursion
    # (with correlated consecutive pairs) must give the same.
    from flightid.identification import ParameterStructure
    from ident_model import discrete_model

    theta = discrete_model()
    structure = ParameterStructure.fc2(theta)
    A = theta[:, :4]
    rng = np.random.default_rng(5)
    starts = np.array([0, 1, 2, 4, 5, 8])                 # runs of consecutive pairs and lone ones
    phi = rng.standard_normal((len(starts), 6))
    n, noise_var = 4, SIGMA**2
    M = np.zeros((n * len(starts), n * (starts.max() + 2)))
    for j, k in enumerate(starts):
        M[n * j:n * j + n, n * (k + 1):n * (k + 2)] = np.eye(n)
        M[n * j:n * j + n, n * k:n * k + n] = -A
    covariance = M @ np.kron(np.eye(starts.max() + 2), np.diag(noise_var)) @ M.T
    C = regressor(structure, phi).reshape(-1, structure.n_unknowns)
    brute = C.T @ np.linalg.solve(covariance, C)
    information = equation_error_information(structure, phi, starts, noise_var=noise_var, A=A)
    np.testing.assert_allclose(information[-1], brute, rtol=1e-9, atol=1e-9 * np.abs(brute).max())
    # more pairs never tell less: every increment is positive semidefinite
    assert all(np.linalg.eigvalsh(b - a).min() > -1e-9 * np.abs(b).max()
               for a, b in zip(information[:-1], information[1:], strict=True))


def test_the_filter_error_information_is_the_steady_filters_sensitivity_sum():
    # The same information as numpy calls on SciPy's Riccati solution: P, K, then s(k+1) = A (I - K) s(k) + C(k).
    import scipy.linalg

    from flightid.identification import ParameterStructure
    from ident_model import discrete_model

    theta = discrete_model()
    structure = ParameterStructure.fc2(theta)
    A, B = theta[:, :4], theta[:, 4:]
    rng = np.random.default_rng(3)
    u = rng.standard_normal((200, 2)) * 0.05
    x = np.zeros((201, 4))
    for k in range(200):
        x[k + 1] = A @ x[k] + B @ u[k]
    noise_var, process_var = SIGMA**2, 0.3 * SIGMA**2
    P = scipy.linalg.solve_discrete_are(A.T, np.eye(4), np.diag(process_var), np.diag(noise_var))
    S_inv = np.linalg.inv(P + np.diag(noise_var))
    closed = A @ (np.eye(4) - P @ S_inv)
    s, expected = np.zeros((4, structure.n_unknowns)), np.zeros((structure.n_unknowns,) * 2)
    for C_k in regressor(structure, np.hstack([x[:-1], u])):
        s = closed @ s + C_k
        expected += s.T @ S_inv @ s
    information = filter_error_information(structure, A, B, x, u, noise_var=noise_var, process_var=process_var)
    np.testing.assert_allclose(information, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())


def test_bound_std_is_the_root_of_the_inverse_diagonal_and_infinite_while_singular():
    rng = np.random.default_rng(1)
    factor = rng.standard_normal((5, 5))
    information = factor @ factor.T + np.eye(5)
    np.testing.assert_allclose(bound_std(information), np.sqrt(np.diag(np.linalg.inv(information))), rtol=1e-12)
    singular = np.diag([1.0, 0.0, 2.0])
    assert np.all(np.isinf(bound_std(singular)))
    assert bound_std(np.stack([information, information])).shape == (2, 5)


@pytest.mark.parametrize("kind", ["doublet", "3211"])
def test_pulse_inputs_reach_their_peak_on_every_surface(kind):
    t = np.arange(0, 40, DT)
    out = designed_input(kind, times_s=t, peak_amplitudes=[1.0, 1.0], period_s=PERIOD, band_hz=(0.2, 1.0),
                         sample_time_s=DT)
    assert np.abs(out).max() == 1.0 and (out != 0).any(axis=0).all()
