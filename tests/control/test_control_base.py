"""Control laws by name (flightid.control.base): the built-in, module:Class, what the loop is
promised of a researcher's law, and the example law of docs/extending.md."""

from pathlib import Path

import numpy as np
import pytest

from control_constants import DT, LIMITS_RAD
from flightid.control import ControllerGains, ModelFollowingController, ReferenceModel
from flightid.control.base import CheckedLaw, ControlLaw, LawCommand, LawGains, make_law, resolve_law
from flightid.errors import InputError

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "flightid_example"
LAW = "flightid_example.laws:FixedGainLaw"


@pytest.fixture
def reference(lateral_continuous):
    A, B = lateral_continuous
    return ReferenceModel.from_plant(A_continuous=A, B_continuous=B, dt=DT, input_limits_rad=LIMITS_RAD)


@pytest.fixture
def context(reference, lateral_discrete):
    A, B = lateral_discrete
    return {"reference": reference, "input_limits_rad": np.array(LIMITS_RAD), "A_start": A, "B_start": B,
            "dt": DT, "effectiveness_signs": None}


@pytest.fixture
def example(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLE))


class OpenLoopLaw:
    """Sends the pilot's input straight to the surfaces: no gains, no feedback (a law for the tests).

    Parameters
    ----------
    input_limits_rad : array_like (m,)
        Surface limits, rad.
    gain : float, default 1.0
        Scale of the pilot's input.
    """

    def __init__(self, *, input_limits_rad, gain=1.0):
        self.limits, self.gain = np.asarray(input_limits_rad), gain

    def adapt(self, *, A_hat, B_hat, previous=None):
        return LawGains()

    def command(self, gains, *, x_plant, x_model, u_model, excitation=None, check_inputs=True):
        return LawCommand.clipped(self.gain * np.asarray(u_model), input_limits_rad=self.limits)


class WrongShapeLaw(OpenLoopLaw):
    def adapt(self, *, A_hat, B_hat, previous=None):
        return LawGains(feedback=np.zeros((1, 1)))


def test_the_built_in_law_is_built_as_the_loop_always_built_it(context, lateral_discrete):
    A, B = lateral_discrete
    law = make_law("model_following", context=context, options={"condition_limit": 1e6})
    assert type(law) is ModelFollowingController and law.condition_limit == 1e6
    direct = ModelFollowingController(reference=context["reference"], input_limits_rad=LIMITS_RAD)
    ours = make_law("model_following", context=context, options={}).adapt(A_hat=A, B_hat=B)
    np.testing.assert_array_equal(ours.feedback, direct.adapt(A_hat=A, B_hat=B).feedback)
    assert isinstance(law, ControlLaw) and resolve_law("model_following").kind == "built-in"


def test_a_researchers_law_is_given_what_it_names_and_checked(context, lateral_discrete):
    A, B = lateral_discrete
    name = f"{__name__}:OpenLoopLaw"
    law = make_law(name, context=context, options={"gain": 0.5})
    assert isinstance(law, CheckedLaw) and resolve_law(name).options == {"gain": 1.0}
    gains = law.adapt(A_hat=A, B_hat=B)
    np.testing.assert_array_equal(gains.feedback, np.zeros((2, 4)))      # None: no state feedback
    assert gains.kept_previous is False and gains.reason is None
    again = law.adapt(A_hat=A, B_hat=B, previous=gains)
    command = law.command(again, x_plant=np.zeros(4), x_model=np.zeros(4), u_model=np.array([1.0, 0.1]))
    np.testing.assert_array_equal(command.u, [LIMITS_RAD[0], 0.05])
    np.testing.assert_array_equal(command.saturated, [True, False])


@pytest.mark.parametrize("name, options, message", [
    ("magic", {}, r"^unknown control law 'magic'; expected model_following, an entry point of group "
                  r"flightid.controllers \(.*\) or module:Class$"),
    ("no_such_module_xyz:Law", {}, "no module named 'no_such_module_xyz'"),
    (f"{__name__}:Nothing", {}, "has no 'Nothing'"),
    ("flightid.errors:InputError", {}, "is not a class with adapt and command methods"),
    (f"{__name__}:OpenLoopLaw", {"gian": 2.0}, "takes no option 'gian'; its options: gain"),
    (f"{__name__}:OpenLoopLaw", {"reference": 2.0}, "reference is given by the loop, not an option"),
    (f"{__name__}:OpenLoopLaw", {"gain": "high"}, None),
    ("model_following", {"state_weight": "heavy"}, "an option has a value of the wrong kind"),
])
def test_bad_laws_are_one_line(context, name, options, message):
    if message is None:        # accepted when built; a law checks its own options' values
        make_law(name, context=context, options=options)
        return
    with pytest.raises(InputError, match=message) as raised:
        make_law(name, context=context, options=options)
    assert "\n" not in str(raised.value)


def test_a_law_that_breaks_the_promise_stops_with_one_line(context, lateral_discrete):
    A, B = lateral_discrete
    law = make_law(f"{__name__}:WrongShapeLaw", context=context, options={})
    with pytest.raises(InputError, match=r"feedback of shape \(1, 1\); expected a finite \(2, 4\) array or None"):
        law.adapt(A_hat=A, B_hat=B)


def test_the_example_law_is_the_adaptive_law_on_the_start_model(example, context, lateral_discrete):
    A, B = lateral_discrete
    law = make_law(LAW, context=context, options={})
    gains = law.adapt(A_hat=0.5 * A, B_hat=0.5 * B)          # the estimate is not used
    adaptive = ModelFollowingController(reference=context["reference"], input_limits_rad=LIMITS_RAD)
    designed: ControllerGains = adaptive.adapt(A_hat=A, B_hat=B)
    np.testing.assert_allclose(gains.feedback, designed.feedback, rtol=1e-9, atol=1e-9)
    rng = np.random.default_rng(1)
    for _ in range(5):
        x_plant, x_model, u_model = rng.normal(0, 0.02, 4), rng.normal(0, 0.02, 4), rng.normal(0, 0.05, 2)
        ours = law.command(gains, x_plant=x_plant, x_model=x_model, u_model=u_model)
        theirs = adaptive.command(designed, x_plant=x_plant, x_model=x_model, u_model=u_model)
        np.testing.assert_allclose(ours.u, theirs.u, rtol=1e-9, atol=1e-12)
        np.testing.assert_array_equal(ours.saturated, theirs.saturated)
