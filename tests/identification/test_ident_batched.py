"""The batched identifiers equal the single-run ones, run by run."""

import numpy as np
import pytest

from flightid.errors import InputError
from flightid.identification import BatchedEstimator, MinimumVariance, WeightedLeastSquares
from ident_model import SIGMA, noisy

CONFIGS = [
    (MinimumVariance, {}),
    (MinimumVariance, {"bias_reduction": False}),
    (MinimumVariance, {"noise_model": "literal"}),
    (MinimumVariance, {"second_moment": "prior"}),
    (MinimumVariance, {"second_moment": "prior", "process_noise": np.full(12, 1e-6)}),
    (MinimumVariance, {"process_noise": np.full(12, 1e-5)}),
    (MinimumVariance, {"known_rows": "correlated"}),
    (WeightedLeastSquares, {}),
    (WeightedLeastSquares, {"forgetting": 0.99}),
]


NUMPY_PATH = [(MinimumVariance, {**o, "compiled": False}) for o in (
    {}, {"bias_reduction": False}, {"process_noise": np.full(12, 1e-5)},
    {"second_moment": "prior", "process_noise": np.full(12, 1e-6)})]


@pytest.mark.parametrize("kind, options", CONFIGS + NUMPY_PATH,
                         ids=[f"{k.__name__}-{o}" for k, o in CONFIGS + NUMPY_PATH])
def test_batched_equals_single_run(kind, options, fc2, theta_true, flight):
    x, u = flight
    runs = 5
    y = noisy(x, SIGMA, runs, seed=11)
    single = kind(structure=fc2, noise_std=SIGMA, **options)
    batch = BatchedEstimator(single)
    q0 = 0.5 * fc2.unknowns(theta_true) * (1 + 0.1 * np.arange(runs))[:, None]
    estimate = batch.initial(q0=q0)
    singles = [single.initial(q0=q) for q in q0]
    for k in range(0, 200, single.ell):
        estimate = batch.update(estimate, y=y[:, k], u=np.repeat(u[k][None], runs, 0), y_next=y[:, k + 1])
        singles = [single.update(e, y=y[i, k], u=u[k], y_next=y[i, k + 1]) for i, e in enumerate(singles)]
    for i, one in enumerate(singles):
        np.testing.assert_allclose(estimate.q[i], one.q, rtol=0, atol=1e-10)
        np.testing.assert_allclose(estimate.P[i], one.P, rtol=0, atol=1e-10)
    assert estimate.updates == singles[0].updates


def test_the_batch_drops_the_known_rows_only_when_they_are_independent(fc2):
    from flightid.identification import kernels

    rows_of = {known: kernels.soa_layout(MinimumVariance(structure=fc2, noise_std=SIGMA, known_rows=known).config)
               for known in ("independent", "correlated")}
    np.testing.assert_array_equal(rows_of["independent"][0], [0, 2])        # FC2: p and beta identified
    np.testing.assert_array_equal(rows_of["independent"][1], np.repeat([0, 1], 6))
    np.testing.assert_array_equal(rows_of["correlated"][0], [0, 1, 2, 3])


def test_nan_run_is_skipped_alone(fc2, theta_true, flight):
    x, u = flight
    y = noisy(x, SIGMA, 3, seed=2)
    y[1, 0, 2] = np.nan
    batch = BatchedEstimator(MinimumVariance(structure=fc2, noise_std=SIGMA))
    start = batch.initial(q0=np.repeat(0.5 * fc2.unknowns(theta_true)[None], 3, 0))
    after = batch.update(start, y=y[:, 0], u=np.repeat(u[0][None], 3, 0), y_next=y[:, 1])
    np.testing.assert_array_equal(after.skipped, [0, 1, 0])
    np.testing.assert_array_equal(after.q[1], start.q[1])
    assert not np.array_equal(after.q[0], start.q[0])


def test_unbatched_options_and_shapes_are_refused(fc2, theta_true):
    with pytest.raises(InputError, match="estimate_noise"):
        BatchedEstimator(MinimumVariance(structure=fc2, noise_std=SIGMA, estimate_noise=True))
    batch = BatchedEstimator(MinimumVariance(structure=fc2, noise_std=SIGMA))
    with pytest.raises(InputError, match="q0"):
        batch.initial(q0=np.zeros(12))
    estimate = batch.initial(q0=np.zeros((2, 12)) + 0.1)
    with pytest.raises(InputError, match="`y`"):
        batch.update(estimate, y=np.zeros((3, 4)), u=np.zeros((2, 2)), y_next=np.zeros((2, 4)))


@pytest.mark.parametrize("options", [{}, {"bias_reduction": False}, {"process_noise": np.full(12, 1e-6)},
                                     {"second_moment": "prior"},
                                     {"second_moment": "prior", "process_noise": np.full(12, 1e-6)}])
def test_compiled_kernel_equals_the_numpy_path(options, fc2, theta_true, flight):
    from flightid.identification import kernels

    if not kernels.AVAILABLE:
        pytest.skip("numba is not installed")
    x, u = flight
    y = noisy(x, SIGMA, 1, seed=4)[0]
    compiled = MinimumVariance(structure=fc2, noise_std=SIGMA, **options)
    numpy_path = MinimumVariance(structure=fc2, noise_std=SIGMA, compiled=False, **options)
    assert compiled.compiled and not numpy_path.compiled
    a = compiled.initial(theta0=0.5 * theta_true)
    b = numpy_path.initial(theta0=0.5 * theta_true)
    for k in range(0, 298, 2):
        a = compiled.update(a, y=y[k], u=u[k], y_next=y[k + 1])
        b = numpy_path.update(b, y=y[k], u=u[k], y_next=y[k + 1])
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a.P, b.P, rtol=0, atol=1e-10)
    assert a.diagnostics["nis"] == pytest.approx(b.diagnostics["nis"], rel=1e-9)


def test_compiled_needs_the_exact_noise_model(fc2):
    with pytest.raises(InputError, match="compiled=True"):
        MinimumVariance(structure=fc2, noise_std=SIGMA, noise_model="literal", compiled=True)


def test_the_closed_loop_term_is_the_same_in_every_form(fc2, theta_true, flight):
    # E{u eta^T} of a closed loop (derivation in docs/closed_loop_bias.md), random but
    # fixed: the numpy path, the compiled single-run kernel and the batch kernel agree on it.
    x, u = flight
    runs = 3
    y = noisy(x, SIGMA, runs, seed=8)
    rng = np.random.default_rng(3)
    cross = 0.3 * rng.standard_normal((150, runs, 2, 4)) * SIGMA**2
    forms = [MinimumVariance(structure=fc2, noise_std=SIGMA, compiled=compiled) for compiled in (True, False)]
    batch = BatchedEstimator(forms[0])
    q0 = np.repeat(0.5 * fc2.unknowns(theta_true)[None], runs, 0)
    estimate = batch.initial(q0=q0)
    singles = [[form.initial(q0=q) for q in q0] for form in forms]
    for step, k in enumerate(range(0, 300, 2)):
        estimate = batch.update(estimate, y=y[:, k], u=np.repeat(u[k][None], runs, 0), y_next=y[:, k + 1],
                                input_noise_cross_covariance=cross[step])
        singles = [[form.update(e, y=y[i, k], u=u[k], y_next=y[i, k + 1], input_noise_cross_covariance=cross[step, i])
                    for i, e in enumerate(ones)] for form, ones in zip(forms, singles, strict=True)]
    plain = BatchedEstimator(MinimumVariance(structure=fc2, noise_std=SIGMA, closed_loop_correction=False))
    without = plain.initial(q0=q0)
    for step, k in enumerate(range(0, 300, 2)):
        without = plain.update(without, y=y[:, k], u=np.repeat(u[k][None], runs, 0), y_next=y[:, k + 1],
                               input_noise_cross_covariance=cross[step])
    for i in range(runs):
        np.testing.assert_allclose(singles[0][i].q, singles[1][i].q, rtol=0, atol=1e-10)
        np.testing.assert_allclose(estimate.q[i], singles[1][i].q, rtol=0, atol=1e-10)
        np.testing.assert_allclose(estimate.P[i], singles[1][i].P, rtol=0, atol=1e-10)
    assert np.max(np.abs(without.q - estimate.q)) > 1e-6           # the term does something
