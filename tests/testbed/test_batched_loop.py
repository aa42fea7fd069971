"""Runs stepped together on the linear plant give each run the single loop's result for its seed."""

import numpy as np
import pytest

from flightid.errors import InputError
from flightid.testbed.batched_loop import run_batch, why_not_batched
from flightid.testbed.loop import run_scenario
from flightid.testbed.parts import truth_for
from flightid.testbed.scenario import Scenario

# Seeds 29 and 35 (MV) and 86 (WLS) meet a false change detection early in a 60 s flight on the
# linear plant, 69 a divergence warning (WLS): each branch of the monitor the batch steps itself.
SEEDS = {"mv": (0, 1, 29, 35), "wls": (0, 69, 86)}


def linear(method: str, **sections) -> Scenario:
    return Scenario().replace(flight={"plant": "linear", "duration_s": 60.0}, estimator={"method": method},
                              **sections)


def flown_both_ways(base: Scenario, seeds) -> list[tuple]:
    truth = truth_for(base)
    scenarios = [base.replace(flight={"seed": seed}) for seed in seeds]
    batch = run_batch(scenarios, truth=truth)
    return list(zip(batch, [run_scenario(s, truth=truth) for s in scenarios], strict=True))


def assert_same_run(batched, single, *, rtol: float) -> None:
    assert batched.columns == single.columns
    assert batched.history.shape == single.history.shape
    if rtol == 0.0:
        np.testing.assert_array_equal(batched.history, single.history)
    else:
        np.testing.assert_allclose(batched.history, single.history, rtol=rtol, atol=1e-12)
    assert batched.counts == single.counts
    assert batched.events == single.events
    assert (batched.completed, batched.end_reason) == (single.completed, single.end_reason)
    np.testing.assert_allclose(batched.final_estimate.P, single.final_estimate.P, rtol=max(rtol, 1e-15), atol=1e-15)
    assert batched.final_estimate.updates == single.final_estimate.updates
    assert batched.final_estimate.skipped == single.final_estimate.skipped


@pytest.mark.parametrize("method", ["mv", "wls"])
def test_each_run_is_the_single_loops_run_of_its_seed(method):
    base = linear(method)
    assert why_not_batched(base) is None
    pairs = flown_both_ways(base, SEEDS[method])
    # MV calls the single run's compiled update run by run: to the bit. WLS is numpy over the
    # run axis, whose products round differently from one run's.
    for batched, single in pairs:
        assert_same_run(batched, single, rtol=0.0 if method == "mv" else 1e-9)
    assert any(single.counts.change_detections for _, single in pairs)
    if method == "wls":
        assert any(single.counts.divergence_warnings for _, single in pairs)


def test_refused_adaptations_keep_the_previous_gains_run_by_run():
    # At a limit of 28 on cond(B_hat^T B_hat) the start estimate (7.3) passes and later ones come
    # and go across it: refusals and resumptions, each with its event.
    base = linear("mv", controller={"options": {"condition_limit": 28.0}})
    for batched, single in flown_both_ways(base, (0, 2)):
        assert single.counts.kept_previous_gains > 0
        assert any(event.text == "adaptation resumed" for event in single.events)
        assert_same_run(batched, single, rtol=0.0)


def test_what_the_batch_does_not_step_flies_one_by_one():
    assert "faults" in why_not_batched(linear("mv", faults={"aileron_effectiveness": 0.5,
                                                            "aileron_loss_time_s": 20.0}))
    assert "jsbsim" in why_not_batched(Scenario())
    assert "ekf" in why_not_batched(linear("ekf"))
    faulted = linear("mv", faults={"outlier_rate": 0.02}).replace(flight={"duration_s": 20.0})
    for batched, single in flown_both_ways(faulted, (0, 1)):
        assert_same_run(batched, single, rtol=0.0)


def test_a_batch_holds_one_scenario():
    with pytest.raises(InputError, match="only in flight.seed"):
        run_batch([linear("mv"), linear("wls")])
