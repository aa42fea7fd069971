"""The compiled kernels run as plain Python too (flightid's path without numba): same results."""

import numpy as np
import pytest

from flightid import compiled
from flightid.aircraft import build_truth_model
from flightid.control.lqr import DOUBLING_MAX_ITERATIONS, DOUBLING_TOLERANCE, bryson_input_weight, doubling_gain
from flightid.control.model_following import DEFAULT_STATE_WEIGHT, _control_law, _design_kernel
from flightid.control.reference import ReferenceModel
from flightid.identification.state_filter import _filter_step

pytestmark = pytest.mark.skipif(not compiled.AVAILABLE, reason="without numba the kernels are Python already")


def both(kernel, *args):
    """The kernel's compiled result and its Python source's result on the same arguments."""
    return kernel(*args), kernel.py_func(*args)


def assert_same(first, second):
    for a, b in zip(first, second, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14)


def test_design_and_control_law_kernels_as_python():
    truth = build_truth_model()
    A, B = np.ascontiguousarray(truth.A), np.ascontiguousarray(truth.B)
    reference = ReferenceModel.from_plant(A_continuous=truth.A_continuous, B_continuous=truth.B_continuous, dt=truth.dt,
                                          input_limits_rad=truth.input_limits_rad)
    Q, R = np.array(DEFAULT_STATE_WEIGHT), bryson_input_weight(truth.input_limits_rad, 2)
    assert_same(*both(doubling_gain, A, B, Q, R, DOUBLING_TOLERANCE, DOUBLING_MAX_ITERATIONS))
    design = both(_design_kernel, 0.5 * A, B, reference.A, reference.B, Q, R, 1e8, DOUBLING_TOLERANCE,
                  DOUBLING_MAX_ITERATIONS)
    assert design[0][0] == design[1][0] == 0
    assert_same(*design)
    _, _, F_x, F_u, K = design[0]
    rng = np.random.default_rng(0)
    arguments = (F_x, F_u, K, rng.normal(size=4), rng.normal(size=4), rng.normal(size=2), rng.normal(size=2),
                 np.array([0.1, 0.2]))
    compiled_law, python_law = (np.empty((4, 2)), np.empty(2, dtype=bool)), (np.empty((4, 2)), np.empty(2, dtype=bool))
    _control_law(*arguments, *compiled_law)
    _control_law.py_func(*arguments, *python_law)
    assert_same(compiled_law, python_law)


def test_filter_and_dense_helpers_as_python():
    rng = np.random.default_rng(1)
    A, B, P = 0.3 * rng.normal(size=(4, 4)), rng.normal(size=(4, 2)), np.eye(4)
    def filter_step(kernel, *args):                  # (outcome, x, P, Ks) into fresh arrays
        x, P_new, K = np.empty(4), np.empty((4, 4)), np.empty((4, 4))
        return kernel(*args, x, P_new, K), x, P_new, K

    for gate, y in ((np.inf, rng.normal(size=4)), (0.0, rng.normal(size=4)),      # accepted, rejected
                    (np.inf, np.array([np.nan, 0.1, -0.2, 0.3]))):                 # one channel missing
        args = (rng.normal(size=4), P, A, B, rng.normal(size=2), y, 0.01 * np.eye(4), 0.1 * np.eye(4), gate)
        assert_same(filter_step(_filter_step, *args), filter_step(_filter_step.py_func, *args))
    a = rng.normal(size=(5, 3))
    assert_same(*both(compiled.thin_svd, a))
    assert both(compiled.is_positive_definite, P) == (True, True)
    assert both(compiled.all_finite, a, np.array([np.nan])) == (False, False)


def test_doubling_with_one_input_leaves_its_arguments_alone():
    # solve_in_place overwrites its right-hand side: with one input B^T is contiguous already and
    # was once overwritten in place on the Python path (found in review).
    import control
    from flightid.compiled import riccati_doubling
    from flightid.control.lqr import lqr_gain

    A, B, Q, R = np.array([[1.1, 0.2], [0.0, 0.9]]), np.array([[1.0], [0.5]]), np.eye(2), np.array([[2.0]])
    K_expected, X_expected, _ = (np.asarray(v) for v in control.dlqr(A, B, Q, R))
    for riccati in (riccati_doubling, riccati_doubling.py_func):
        B_before = B.copy()
        converged, X = riccati(A, B, Q, R, DOUBLING_TOLERANCE, DOUBLING_MAX_ITERATIONS)
        assert converged and np.array_equal(B, B_before)
        np.testing.assert_allclose(X, X_expected, rtol=1e-10)
    np.testing.assert_allclose(lqr_gain(A, B, Q=Q, R=R), K_expected, rtol=1e-10)
