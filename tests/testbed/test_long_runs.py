"""Long runs: the covariance stays symmetric positive definite and the loop bounded."""

import numpy as np
import pytest

from flightid.testbed.loop import ClosedLoop
from flightid.testbed.records import TRACKING_START_S
from flightid.testbed.scenario import Scenario


def check_long_run(scenario):
    result = ClosedLoop(scenario).run()
    assert result.completed, result.end_reason
    P = np.asarray(result.final_estimate.P)
    np.testing.assert_allclose(P, P.T, rtol=0, atol=1e-12 * np.max(np.abs(P)))
    assert np.min(np.linalg.eigvalsh(P)) > 0 and np.all(np.isfinite(P))
    assert result.counts.estimator_resets == 0
    # Once the first estimates have settled (the paper's 15 s), the aircraft banks as the reference
    # model does (measured: within 6.6 deg over 10 min on JSBSim), never beyond 45 deg; the start,
    # from estimates at 50 % with the excitation on, stays below 60 deg (measured 49.6 on JSBSim).
    t, phi, model = result.column("time_s"), result.column("true_phi"), result.column("model_phi")
    settled = t >= TRACKING_START_S
    assert np.max(np.abs(phi[settled] - model[settled])) < np.radians(10)
    assert np.max(np.abs(phi[settled])) < np.radians(45) and np.max(np.abs(phi)) < np.radians(60)
    assert result.summary()["tracking"]["relative_rms_error_after_15s"] < 0.2
    return result


def test_one_simulated_hour_on_the_linear_plant():
    check_long_run(Scenario().replace(flight={"plant": "linear", "duration_s": 3600.0}))


@pytest.mark.jsbsim
def test_ten_simulated_minutes_on_jsbsim():
    result = check_long_run(Scenario().replace(flight={"duration_s": 600.0}))
    assert result.counts.samples == 3001
