"""Long runs: the covariance stays symmetric positive definite and the loop bounded."""

import numpy as np
import pytest

from flightid.testbed.loop import ClosedLoop
from flightid.testbed.scenario import Scenario


def check_long_run(scenario, max_bank_deg):
    result = ClosedLoop(scenario).run()
    assert result.completed, result.end_reason
    P = np.asarray(result.final_estimate.P)
    np.testing.assert_allclose(P, P.T, rtol=0, atol=1e-12 * np.max(np.abs(P)))
    assert np.min(np.linalg.eigvalsh(P)) > 0 and np.all(np.isfinite(P))
    assert result.counts.estimator_resets == 0
    assert np.max(np.abs(result.column("true_phi"))) < np.radians(max_bank_deg)
    assert result.summary()["tracking"]["roll_rate_relative_rms_error_after_15s"] < 0.2
    return result


def test_one_simulated_hour_on_the_linear_plant():
    check_long_run(Scenario().replace(flight={"plant": "linear", "duration_s": 3600.0}), max_bank_deg=45)


@pytest.mark.jsbsim
def test_ten_simulated_minutes_on_jsbsim():
    result = check_long_run(Scenario().replace(flight={"duration_s": 600.0}), max_bank_deg=45)
    assert result.counts.samples == 3001
