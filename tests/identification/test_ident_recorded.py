"""The library of recorded data (flightid.identification.recorded): the sample grid, gaps, refused
pairs, the schedule's phase and the bound."""

import numpy as np
import pytest

from flightid.errors import InputError
from flightid.identification import identify, make_estimator
from flightid.identification.recorded import equation_error_bound, sample_numbers
from ident_model import SIGMA, T, noisy


def test_sample_numbers_place_rows_on_the_grid_across_gaps():
    times = 3.0 + T * np.array([0, 1, 2, 5, 6, 7, 20])
    k, dt = sample_numbers(times)
    assert dt == 0.2 and k.tolist() == [0, 1, 2, 5, 6, 7, 20]
    k, dt = sample_numbers(times, sample_time=0.1)            # a known T: every row is two samples apart
    assert dt == 0.1 and k.tolist() == [0, 2, 4, 10, 12, 14, 40]


@pytest.mark.parametrize(("times", "message"), [
    ([0.0, 0.2, np.nan], r"^row 2: time nan is not a finite number"),
    ([0.0, 0.2, 0.2, 0.4], r"^row 1 and row 2: the same time 0\.2; expected strictly increasing"),
    ([0.0, 0.2, 0.1], r"^row 2: time 0\.1 is before row 1's 0\.2"),
    ([0.0, 0.2, 0.4, 0.65, 0.8], r"^row 3 \(0\.65\): not on the sample grid 0 \+ k T, T = 0\.2"),
    ([0.0, 0.2, 1e6], r"^row 0 to row 2: 3 rows span 5e\+06 samples"),
])
def test_sample_numbers_refuse_what_is_not_a_sampled_record(times, message):
    with pytest.raises(InputError, match=message):
        sample_numbers(times)


def test_a_gap_skips_exactly_the_pairs_it_touches(fc2, theta_true, flight):
    # Rows 100..109 removed: the same as their samples missing (NaN) on every row kept.
    x, u = flight
    y = noisy(x, SIGMA, 1, seed=2)[0]
    kept = np.r_[0:100, 110:301]
    times = T * np.arange(301)
    holed = y.copy()
    holed[100:110] = np.nan
    for method in ("wls", "ekf"):
        gap = identify(y[kept], u[kept[:-1]], fc2, method=method, noise_std=SIGMA, theta0=0.5 * theta_true,
                       sample_times=times[kept])
        nan = identify(holed, u, fc2, method=method, noise_std=SIGMA, theta0=0.5 * theta_true)
        np.testing.assert_array_equal(gap.sample_index, nan.sample_index)
        np.testing.assert_array_equal(gap.history, nan.history)
        assert gap.estimate.updates == nan.estimate.updates == 300 - 11     # pairs from 99 to 109 touch the gap
        assert gap.pairs_across_gaps == 11 and gap.pairs_missing_values == 0 and nan.pairs_missing_values == 11
        assert gap.sample_time == 0.2 and gap.absorbed.sum() == 289
        assert "skipped: 11 across 1 gap(s) in the record (19.8-22 s)" in gap.pairs_text()


def test_refused_pairs_and_the_schedule_phase(fc2, theta_true, flight):
    x, u = flight
    y = noisy(x, SIGMA, 1, seed=2)[0]
    valid = np.ones(300, dtype=bool)
    valid[[5, 77]] = False                                        # pair 5 is off the schedule (odd pairs only)
    result = identify(y, u, fc2, method="wls", noise_std=SIGMA, theta0=0.5 * theta_true, ell=2, first_pair=1,
                      pair_valid=valid)
    np.testing.assert_array_equal(result.sample_index, np.arange(1, 300, 2))
    estimator = make_estimator("wls", structure=fc2, noise_std=SIGMA, ell=2)
    estimate = estimator.initial(theta0=0.5 * theta_true)
    for k in range(1, 300, 2):
        if valid[k]:
            estimate = estimator.update(estimate, y=y[k], u=u[k], y_next=y[k + 1])
    np.testing.assert_array_equal(result.estimate.q, estimate.q)
    assert result.pairs_refused == 2 and result.estimate.skipped == 2 and result.estimate.updates == 148
    with pytest.raises(InputError, match=r"`first_pair` is 2\. Expected an integer from 0 to 1\."):
        identify(y, u, fc2, method="wls", noise_std=SIGMA, ell=2, first_pair=2)


def test_too_few_usable_pairs_is_an_input_error(fc2, flight):
    x, u = flight
    y = noisy(x, SIGMA, 1, seed=2)[0]
    y[12:] = np.nan
    with pytest.raises(InputError, match=r"^11 usable pair\(s\) of 300 scheduled \(289 with a missing value, 0 across "
                                         r"gaps, 0 refused\); expected at least 12, the number of unknowns$"):
        identify(y, u, fc2, method="wls", noise_std=SIGMA)


def test_the_bound_of_the_absorbed_pairs(fc2, theta_true, flight):
    # On the noise-free states of a linear model the reachable model is the model itself.
    x, u = flight
    y = noisy(x, SIGMA, 1, seed=2)[0]
    result = identify(y, u, fc2, method="mv", noise_std=SIGMA, theta0=0.5 * theta_true)
    reachable, bound = equation_error_bound(result, x, u, noise_std=SIGMA)
    np.testing.assert_allclose(reachable, fc2.unknowns(theta_true), rtol=1e-9)
    assert np.all(np.isfinite(bound) & (bound > 0))
    # The error of the estimate is of the bound's size, not of the estimator's own.
    assert np.median(np.abs(result.estimate.q - reachable) / bound) < 3
