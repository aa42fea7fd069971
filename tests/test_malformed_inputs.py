"""Property-based: malformed and extreme inputs end in one clear error (or a counted skip), never a crash."""

import json
import string

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flightid.errors import EstimatorError, InputError

FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def truth_dict():
    from flightid.aircraft import build_truth_model

    return build_truth_model().to_dict()


toml_values = st.one_of(st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
                        st.text(string.ascii_letters, max_size=8), st.booleans(),
                        st.lists(st.floats(-1e3, 1e3), max_size=5))


@FAST
@given(section=st.sampled_from(["flight", "timing", "estimator", "noise", "pilot", "reference_model", "telemetry",
                                "faults", "monitor", "bogus"]),
       key=st.sampled_from(["plant", "duration_s", "seed", "dt_s", "method", "std", "scale", "design", "realtime",
                            "outlier_rate", "dropout_state", "gate_probability", "frequency_hz", "nonsense"]),
       value=toml_values)
def test_scenario_reader_gives_a_clear_error_or_a_scenario(tmp_path_factory, section, key, value):
    import tomli_w

    from flightid.testbed.scenario import Scenario

    path = tmp_path_factory.mktemp("toml") / "scenario.toml"
    path.write_text(tomli_w.dumps({section: {key: value}}))
    try:
        Scenario.load(path)
    except InputError as error:
        assert str(path) in str(error) and "\n" not in str(error)


@FAST
@given(text=st.text(max_size=200))
def test_scenario_reader_on_arbitrary_text(tmp_path_factory, text):
    from flightid.testbed.scenario import Scenario

    path = tmp_path_factory.mktemp("toml") / "scenario.toml"
    path.write_text(text)
    try:
        Scenario.load(path)
    except InputError as error:
        assert str(path) in str(error)


@FAST
@given(key=st.sampled_from(["A", "B", "A_continuous", "dt", "states", "condition", "trim", "version", "format"]),
       value=st.one_of(st.none(), st.integers(), st.floats(allow_nan=True), st.text(max_size=5),
                       st.lists(st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=6), max_size=6),
                       st.dictionaries(st.text(max_size=4), st.integers(), max_size=3)))
def test_truth_model_reader_gives_a_clear_error(tmp_path_factory, truth_dict, key, value):
    from flightid.aircraft import TruthModel

    data = dict(truth_dict)
    data[key] = value
    path = tmp_path_factory.mktemp("json") / "model.json"
    path.write_text(json.dumps(data))
    try:
        TruthModel.load(path)
    except InputError as error:
        assert str(path) in str(error)


@FAST
@given(cells=st.lists(st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                                         st.text(string.ascii_letters + "-.,", max_size=4)),
                               min_size=7, max_size=7), min_size=0, max_size=12))
def test_identify_csv_reader_gives_a_clear_error_or_a_result(tmp_path_factory, cells, capsys):
    from flightid.cli import main

    path = tmp_path_factory.mktemp("csv") / "data.csv"
    rows = ["time,p,r,beta,phi,aileron,rudder"] + [",".join(c.replace(",", ";") for c in row) for row in cells]
    path.write_text("\n".join(rows) + "\n")
    code = main(["identify", "--csv", str(path)])
    err = capsys.readouterr().err
    assert code in (0, 2)
    if code == 2:
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


extreme = st.floats(allow_nan=True, allow_infinity=True, width=64) | st.sampled_from([1e300, -1e300, 1e-300, 0.0])


@FAST
@given(method=st.sampled_from(["mv", "wls", "ekf", "sa", "bcls", "iv"]),
       y=st.lists(extreme, min_size=4, max_size=4), u=st.lists(extreme, min_size=2, max_size=2),
       y_next=st.lists(extreme, min_size=4, max_size=4))
def test_estimators_skip_or_refuse_extreme_samples(method, y, u, y_next):
    from flightid.aircraft.truth_model import TruthModel  # noqa: F401  (import check only)
    from flightid.identification import ParameterStructure, make_estimator

    theta = np.hstack([np.eye(4) * 0.9, np.ones((4, 2)) * 0.1])
    structure = ParameterStructure.fc2(theta)
    estimator = make_estimator(method, structure=structure, noise_std=np.full(4, 0.01))
    estimate = estimator.initial(theta0=theta)
    sample_finite = np.all(np.isfinite(np.concatenate([y, u, y_next])))
    try:
        after = estimator.update(estimate, y=y, u=u, y_next=y_next)
    except EstimatorError:
        # A named numerical failure, for an extreme finite sample only: a non-finite one is skipped.
        assert sample_finite
        return
    if not sample_finite:
        assert after.skipped == estimate.skipped + 1
        np.testing.assert_array_equal(after.q, estimate.q)
    else:
        assert np.all(np.isfinite(after.q)) and np.all(np.isfinite(after.P))


@FAST
@given(shape=st.sampled_from([(3,), (5,), (4, 1), (), (2, 2)]))
def test_estimator_shape_errors_name_the_argument(shape):
    from flightid.identification import ParameterStructure, make_estimator

    theta = np.hstack([np.eye(4) * 0.9, np.ones((4, 2)) * 0.1])
    estimator = make_estimator("mv", structure=ParameterStructure.fc2(theta), noise_std=np.full(4, 0.01))
    with pytest.raises(InputError, match="`y`"):
        estimator.update(estimator.initial(theta0=theta), y=np.zeros(shape), u=np.zeros(2), y_next=np.zeros(4))
