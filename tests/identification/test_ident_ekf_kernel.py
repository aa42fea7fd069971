"""The EKF's compiled update gives the numpy path's numbers (flightid.identification.kalman)."""

from dataclasses import replace

import numpy as np
import pytest

from flightid.identification import ParameterStructure
from flightid.identification.base import InnovationCovarianceError
from flightid.identification.kalman import ExtendedKalman
from ident_model import SIGMA, noisy

pytestmark = pytest.mark.skipif(not ExtendedKalman.compiled, reason="numba is not installed: only the numpy path runs")

RTOL = 1e-12


@pytest.fixture
def numpy_path(monkeypatch):
    """Switch ExtendedKalman to its numpy path (the choice its class makes) for a call."""
    def run(work):
        with monkeypatch.context() as patch:
            patch.setattr(ExtendedKalman, "compiled", False)
            return work()
    return run


def assert_same_to_rounding(compiled, numpy_estimate):
    """q, P, the carried state and the diagnostics agree to RTOL relative.

    An entry that comes out near zero (a14, the bank angle's weight in the roll row, is about 0;
    a cross-covariance changes sign) carries the rounding of the terms that cancel in it, which
    are of the size of its standard errors, not of itself. So each entry may also differ by RTOL
    times its scale: sqrt(P_aa P_bb) for a covariance (its Cauchy-Schwarz bound), sqrt(P_kk) for
    a parameter and the state's standard error for a state.
    """
    joint = numpy_estimate.state["P_joint"]
    joint_std = np.sqrt(np.diag(joint))
    n = joint.shape[0] - numpy_estimate.q.size
    pairs = [(compiled.q, numpy_estimate.q, joint_std[n:]),
             (compiled.state["x"], numpy_estimate.state["x"], joint_std[:n]),
             (compiled.P, numpy_estimate.P, np.outer(joint_std[n:], joint_std[n:])),
             (compiled.state["P_joint"], joint, np.outer(joint_std, joint_std)),
             (compiled.diagnostics["innovation"], numpy_estimate.diagnostics["innovation"], SIGMA)]
    if "Q_x" in numpy_estimate.state:                                   # the process noise it adapts
        pairs.append((compiled.state["Q_x"], numpy_estimate.state["Q_x"], SIGMA**2))
    for actual, expected, scale in pairs:
        assert np.all(np.abs(actual - expected) <= RTOL * (np.abs(expected) + scale)), np.max(
            np.abs(actual - expected) / (np.abs(expected) + scale))
    assert compiled.diagnostics["nis"] == pytest.approx(numpy_estimate.diagnostics["nis"], rel=RTOL)
    assert (compiled.updates, compiled.skipped) == (numpy_estimate.updates, numpy_estimate.skipped)


def fly_both(estimator, numpy_path, y, u, *, start, pairs, change=None):
    """Update the compiled and the numpy path side by side on the pairs (k, k+1) of ``pairs``,
    comparing every estimate; ``change(k, estimate)`` may replace the estimate before update k."""
    compiled = numpy_estimate = estimator.initial(theta0=start)
    for k in pairs:
        if change is not None:
            compiled, numpy_estimate = change(k, compiled), change(k, numpy_estimate)
        compiled = estimator.update(compiled, y=y[k], u=u[k], y_next=y[k + 1])
        numpy_estimate = numpy_path(lambda e=numpy_estimate, k=k: estimator.update(e, y=y[k], u=u[k], y_next=y[k + 1]))
        assert_same_to_rounding(compiled, numpy_estimate)
    return compiled, numpy_estimate


def widen_or_reset(k, estimate):
    """A widened P after a detected change (k = 100, 200) and a P reset after a fault (k = 150)."""
    if k in (100, 200):
        return estimate.widened(relative_std=0.2, absolute_std=0.01)
    if k == 150:
        return replace(estimate, P=np.diag(np.abs(estimate.q) + 0.1) ** 2)
    return estimate


CASES = {
    "defaults": ({}, (0, 2), range(299), None),
    "fixed process noise": ({"process_noise_window": 0}, (0, 2), range(299), None),
    "process noise over 20 updates": ({"process_noise_window": 20}, (0, 2), range(299), widen_or_reset),
    # gaps every 40 samples: those pairs do not continue the previous one, the state block restarts
    "restarts": ({}, (0, 2), [k for k in range(299) if k % 40 != 39], None),
    "widened P": ({}, (0, 2), range(299), widen_or_reset),
    "random walk": ({"parameter_process_noise": np.full(12, 1e-6)}, (0, 2), range(299), widen_or_reset),
    "full random-walk matrix": ({"parameter_process_noise": 1e-6 * (np.eye(12) + 0.5 * np.eye(12, k=1)
                                                                     + 0.5 * np.eye(12, k=-1))}, (0, 2), range(299),
                                None),
    "output error": ({"state_process_fraction": 0.01}, (0, 2), range(299), None),
    "state process std": ({"state_process_std": [0.01, 0.02, 0.005, 0.0]}, (0, 2), range(299), None),
    "three rows": ({"parameter_process_noise": np.full(18, 1e-7)}, (0, 1, 2),
                   [k for k in range(299) if k % 70 != 69], widen_or_reset),
}


@pytest.mark.parametrize("case", list(CASES))
def test_compiled_step_equals_the_numpy_step(case, theta_true, flight, numpy_path):
    options, rows, pairs, change = CASES[case]
    x, u = flight
    y = noisy(x, SIGMA, 1, seed=11)[0]
    structure = ParameterStructure.rows_unknown(theta_true, rows)
    estimator = ExtendedKalman(structure=structure, noise_std=SIGMA, **options)
    assert estimator.compiled and not estimator._numpy_step
    compiled, _ = fly_both(estimator, numpy_path, y, u, start=0.5 * theta_true, pairs=pairs, change=change)
    assert compiled.updates == len(pairs)


def test_the_filter_learns_with_the_compiled_step(fc2, theta_true, flight):
    # not only equal to the numpy path: close to the truth after 60 s of noisy flight
    x, u = flight
    y = noisy(x, SIGMA, 1, seed=12)[0]
    estimator = ExtendedKalman(structure=fc2, noise_std=SIGMA)
    estimate = estimator.initial(theta0=0.5 * theta_true)
    for k in range(300):
        estimate = estimator.update(estimate, y=y[k], u=u[k], y_next=y[k + 1])
    truth = fc2.unknowns(theta_true)
    assert np.all(np.abs(estimate.q - truth) < 5 * estimate.std + 0.02)


def test_a_singular_innovation_covariance_fails_as_the_numpy_path_does(fc2, theta_true, numpy_path):
    # No noise and no process noise: the rows without unknowns (r, phi) have S = 0.
    estimator = ExtendedKalman(structure=fc2, noise_std=0.0)
    estimate = estimator.initial(theta0=theta_true)
    pair = {"y": np.full(4, 0.1), "u": np.full(2, 0.01), "y_next": np.full(4, 0.1)}
    with pytest.raises(InnovationCovarianceError) as compiled_error:
        estimator.update(estimate, **pair)
    with pytest.raises(InnovationCovarianceError) as numpy_error:
        numpy_path(lambda: estimator.update(estimate, **pair))
    assert "not positive definite" in str(compiled_error.value)
    assert str(compiled_error.value) == str(numpy_error.value)


def test_closed_loop_history_is_the_same_with_either_step(numpy_path):
    from flightid.testbed.loop import run_scenario
    from flightid.testbed.scenario import Scenario

    scenario = Scenario().replace(flight={"plant": "linear", "duration_s": 60})
    assert scenario.estimator.method == "ekf"
    compiled = run_scenario(scenario)
    numpy_run = numpy_path(lambda: run_scenario(scenario))
    assert compiled.completed and numpy_run.completed
    assert compiled.counts == numpy_run.counts and compiled.counts.identifications > 250
    np.testing.assert_allclose(compiled.history, numpy_run.history, rtol=1e-9, atol=1e-12, equal_nan=True)
