"""Method names resolved in one place (flightid.identification.registry): built-ins, variants,
module:Class, and the builder that takes them all (entry points: tests/testbed/test_extending.py)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flightid.errors import InputError
from flightid.identification import identify, make_estimator
from flightid.identification.registry import (
    METHODS,
    VARIANTS,
    UnknownMethodError,
    available_methods,
    estimator_class,
    estimator_options,
    expanded_variant,
    resolve_method,
)
from ident_model import SIGMA

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "flightid_example"
RLS = "flightid_example.rls:ForgettingRLS"


@pytest.fixture
def example(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLE))


@pytest.fixture
def noisy_flight(flight):
    x, u = flight
    return x + np.random.default_rng(3).standard_normal(x.shape) * SIGMA, u


def test_every_built_in_and_variant_resolves_to_its_class():
    for name in METHODS:
        method = resolve_method(name)
        assert (method.kind, method.base) == ("built-in", name) and method.variant is None
    for name, variant in VARIANTS.items():
        method = resolve_method(name)
        assert method.kind == "variant" and method.base == variant.method
        assert method.estimator_class() is estimator_class(variant.method)
    assert [m.name for m in available_methods()][:len(METHODS) + len(VARIANTS)] == [*METHODS, *VARIANTS]


def test_a_variant_sets_its_options_and_given_ones_override_them(fc2):
    assert make_estimator("mv_paper", structure=fc2, noise_std=SIGMA).options["closed_loop_correction"] is False
    assert make_estimator("mv_nobr", structure=fc2, noise_std=SIGMA).options["bias_reduction"] is False
    assert make_estimator("mv_nobr", structure=fc2, noise_std=SIGMA, bias_reduction=True).options["bias_reduction"]
    np.testing.assert_allclose(make_estimator("ekf_oe", structure=fc2, noise_std=SIGMA).options["state_process_std"],
                               0.01 * SIGMA)
    assert expanded_variant("mv_paper") == ("mv", {"closed_loop_correction": False})
    assert expanded_variant("mv") == ("mv", {}) and expanded_variant("mv_rw") == ("mv_rw", {})


def test_mv_rw_is_the_fault_tables_random_walk_scaled_to_the_start_model(fc2, theta_true):
    estimator = make_estimator("mv_rw", structure=fc2, noise_std=SIGMA, start_theta=theta_true)
    q = np.abs(fc2.unknowns(theta_true))
    np.testing.assert_array_equal(np.diag(estimator.config.process_noise), (0.01 * (q + 0.01)) ** 2)
    with pytest.raises(InputError, match="'mv_rw' scales its options .*give start_theta"):
        make_estimator("mv_rw", structure=fc2, noise_std=SIGMA)
    given = make_estimator("mv_rw", structure=fc2, noise_std=SIGMA, process_noise=np.full(12, 1e-8))
    np.testing.assert_array_equal(np.diag(given.config.process_noise), np.full(12, 1e-8))


def test_a_researchers_class_by_module_and_class(example, fc2):
    method = resolve_method(RLS)
    assert method.kind == "module:Class" and method.base is None
    estimator = make_estimator(RLS, structure=fc2, noise_std=SIGMA, forgetting=0.99)
    assert type(estimator).__name__ == "ForgettingRLS" and estimator.options["forgetting"] == 0.99
    assert estimator_options(method.estimator_class()) == {"forgetting": 0.995, "ell": None}
    with pytest.raises(InputError, match="takes no option 'gain'; its options: ell, forgetting"):
        make_estimator(RLS, structure=fc2, noise_std=SIGMA, gain=1.0)
    with pytest.raises(InputError, match="forgetting"):
        make_estimator(RLS, structure=fc2, noise_std=SIGMA, forgetting=2.0)


def test_the_example_rls_is_wls_with_forgetting(example, fc2, theta_true, noisy_flight):
    y, u = noisy_flight
    mine = identify(y, u, fc2, method=RLS, noise_std=SIGMA, theta0=0.5 * theta_true, forgetting=0.99)
    wls = identify(y, u, fc2, method="wls", noise_std=SIGMA, theta0=0.5 * theta_true, forgetting=0.99)
    np.testing.assert_allclose(mine.theta, wls.theta, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(mine.P, wls.P, rtol=1e-6, atol=1e-14)
    assert mine.estimate.diagnostics["nis"] == pytest.approx(wls.estimate.diagnostics["nis"], rel=1e-6)


def test_identify_takes_variant_names(fc2, theta_true, noisy_flight):
    y, u = noisy_flight
    paper = identify(y, u, fc2, method="mv_nobr", noise_std=SIGMA, theta0=0.5 * theta_true)
    plain = identify(y, u, fc2, method="mv", noise_std=SIGMA, theta0=0.5 * theta_true, bias_reduction=False)
    np.testing.assert_array_equal(paper.theta, plain.theta)


@pytest.mark.parametrize("name, message", [
    ("rls", r"^Unknown method 'rls'\. Expected a built-in \(mv, .*, a variant \(mv_paper, .* or module:Class\.$"),
    ("", "Unknown method ''"),
    ("no_such_module_xyz:Thing", r"^method 'no_such_module_xyz:Thing': no module named 'no_such_module_xyz'; "
                                 "expected an importable module"),
    ("flightid.errors:Nothing", r"^method 'flightid.errors:Nothing': module 'flightid.errors' has no 'Nothing'"),
    ("flightid.errors:InputError", r"InputError is the class InputError, not a subclass; expected a subclass of "
                                   r"flightid.identification.base.RecursiveEstimator$"),
    ("flightid.errors:FlightIdError.mro", "is a builtin_function_or_method"),
    (":Thing", "is not module:Class"),
])
def test_bad_names_are_one_line(name, message):
    with pytest.raises(InputError, match=message) as raised:
        resolve_method(name)
    assert "\n" not in str(raised.value)
    assert isinstance(raised.value, UnknownMethodError) == (":" not in name)


def test_a_module_that_fails_to_import_is_one_line(tmp_path, monkeypatch):
    (tmp_path / "broken_estimator.py").write_text("import numpy\nraise RuntimeError('no licence file')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(InputError, match="importing 'broken_estimator' failed: RuntimeError: no licence file"):
        resolve_method("broken_estimator:Estimator")


def test_the_registry_is_light_to_import():
    code = ("import sys, flightid.identification.registry as r; r.resolve_method('mv_paper'); "
            "print(sorted(m for m in ('numba', 'scipy', 'jsbsim') if m in sys.modules))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert run.stdout.strip() == "[]"
