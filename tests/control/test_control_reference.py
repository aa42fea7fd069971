import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from control_constants import DT, LIMITS_RAD, TAN_THETA
from flightid.control import HandlingQualities, ReferenceModel
from flightid.errors import InputError


def _plant_dutch_roll_frequency(A):
    eigenvalues = np.linalg.eigvals(A)
    return float(np.abs(eigenvalues[np.argmax(eigenvalues.imag)]))


@pytest.mark.parametrize("feedback", ["sampled", "continuous"])
def test_modes_meet_level1_targets(lateral_continuous, feedback):
    A, B = lateral_continuous
    ref = ReferenceModel.from_plant(
        A_continuous=A, B_continuous=B, dt=DT, input_limits_rad=LIMITS_RAD, handling_qualities=HandlingQualities(),
        feedback=feedback
    )
    modes = ref.modes()
    assert set(modes) == {"roll", "spiral", "dutch_roll"}
    assert modes["roll"].time_constant_s == pytest.approx(0.4, rel=1e-9)
    assert modes["roll"].time_constant_s <= 1.0
    assert modes["spiral"].time_constant_s == pytest.approx(5.0, rel=1e-9)
    assert modes["spiral"].eigenvalue.real < 0.0
    assert modes["dutch_roll"].damping == pytest.approx(0.6, rel=1e-9)
    assert modes["dutch_roll"].damping >= 0.4
    # None keeps the plant's Dutch-roll natural frequency
    assert modes["dutch_roll"].frequency_rad_s == pytest.approx(_plant_dutch_roll_frequency(A), rel=1e-9)
    assert modes["dutch_roll"].frequency_rad_s >= 1.0
    assert all(mode.meets_level1 for mode in modes.values())
    for mode in modes.values():
        assert mode.eigenvalue_discrete == pytest.approx(np.exp(mode.eigenvalue * DT), abs=1e-12)


def test_explicit_dutch_roll_frequency(lateral_continuous):
    A, B = lateral_continuous
    hq = HandlingQualities(dutch_roll_frequency_rad_s=3.0)
    ref = ReferenceModel.from_plant(A_continuous=A, B_continuous=B, dt=DT, input_limits_rad=LIMITS_RAD,
                                    handling_qualities=hq, feedback="sampled")
    assert ref.modes()["dutch_roll"].frequency_rad_s == pytest.approx(3.0, rel=1e-9)


def test_sampled_design_is_reachable_by_the_nominal_plant(lateral_continuous, lateral_discrete):
    A, B = lateral_continuous
    Ad, Bd = lateral_discrete
    ref = ReferenceModel.from_plant(A_continuous=A, B_continuous=B, dt=DT, input_limits_rad=LIMITS_RAD,
                                    feedback="sampled")
    np.testing.assert_allclose(ref.B, Bd, rtol=0, atol=1e-14)
    np.testing.assert_allclose(ref.A, Ad - Bd @ ref.state_feedback, rtol=0, atol=1e-14)
    assert ref.unreachable_residual() < 1e-12
    assert ref.dt == DT


def test_continuous_design_keeps_bank_row_and_is_only_nearly_reachable(lateral_continuous):
    A, B = lateral_continuous
    ref = ReferenceModel.from_plant(A_continuous=A, B_continuous=B, dt=DT, input_limits_rad=LIMITS_RAD,
                                    feedback="continuous")
    closed = A - B @ ref.state_feedback
    np.testing.assert_array_equal(closed[3], A[3])
    assert 1e-4 < ref.unreachable_residual() < 0.05


def test_sampled_model_is_the_aircraft_under_held_inputs_with_kinematic_bank(lateral_continuous):
    """x_m(k+1) is the continuous plant integrated over one period with u = -F x_m(k) + u_m held,
    and phi advances by the integral of p + tan(theta) r: the bank row is kinematic."""
    A, B = lateral_continuous
    ref = ReferenceModel.from_plant(A_continuous=A, B_continuous=B, dt=DT, input_limits_rad=LIMITS_RAD,
                                    feedback="sampled")
    x0 = np.array([0.1, -0.05, 0.02, 0.3])
    u_m = np.array([0.05, -0.02])
    held = -ref.state_feedback @ x0 + u_m

    def rates(_, z):
        x = z[:4]
        return np.concatenate([A @ x + B @ held, [x[0] + TAN_THETA * x[1]]])

    solution = scipy.integrate.solve_ivp(
        rates, (0.0, DT), np.concatenate([x0, [0.0]]), rtol=1e-12, atol=1e-14, method="DOP853"
    )
    end = solution.y[:, -1]
    np.testing.assert_allclose(ref.step(x0, u_m), end[:4], rtol=0, atol=1e-10)
    assert ref.step(x0, u_m)[3] - x0[3] == pytest.approx(end[4], abs=1e-10)


def test_step_is_the_difference_equation(lateral_continuous):
    A, B = lateral_continuous
    ref = ReferenceModel.from_plant(A_continuous=A, B_continuous=B, dt=DT, input_limits_rad=LIMITS_RAD)
    x, u = np.array([0.1, 0.2, -0.03, 0.4]), np.array([0.01, -0.02])
    np.testing.assert_allclose(ref.step(x, u), ref.A @ x + ref.B @ u, rtol=0, atol=1e-15)


def test_level1_verdicts_on_a_direct_model():
    # continuous poles: roll -1/1.5 (too slow), spiral +ln2/20 (doubles in 20 s: level 1),
    # Dutch roll zeta 0.3 (too low) at 2 rad/s
    w, zeta = 2.0, 0.3
    sigma, wd = -zeta * w, w * np.sqrt(1 - zeta**2)
    Ac = np.zeros((4, 4))
    Ac[0, 0], Ac[1, 1] = -1 / 1.5, np.log(2) / 20
    Ac[2:, 2:] = [[sigma, wd], [-wd, sigma]]
    ref = ReferenceModel(A=scipy.linalg.expm(Ac * DT), B=np.ones((4, 1)), dt=DT)
    modes = ref.modes()
    assert not modes["roll"].meets_level1
    assert modes["spiral"].meets_level1
    assert modes["spiral"].time_constant_s < 0
    assert not modes["dutch_roll"].meets_level1
    assert modes["dutch_roll"].damping == pytest.approx(zeta, rel=1e-9)
    fast_divergence = Ac.copy()
    fast_divergence[1, 1] = np.log(2) / 5
    assert not ReferenceModel(A=scipy.linalg.expm(fast_divergence * DT), B=np.ones((4, 1)), dt=DT).modes()[
        "spiral"
    ].meets_level1


@pytest.mark.parametrize(
    "kwargs",
    [
        {"dutch_roll_damping": 1.2},
        {"dutch_roll_damping": 0.0},
        {"roll_time_constant_s": -0.4},
        {"roll_time_constant_s": 6.0, "spiral_time_constant_s": 5.0},
        {"dutch_roll_frequency_rad_s": 0.0},
    ],
)
def test_bad_handling_qualities_raise(kwargs):
    with pytest.raises(InputError):
        HandlingQualities(**kwargs)


def test_shape_errors_name_argument_and_shapes(lateral_continuous):
    A, B = lateral_continuous
    with pytest.raises(InputError, match=r"`A_continuous` \(3, 4\) are inconsistent. Expected \(4, 4\)"):
        ReferenceModel.from_plant(A_continuous=A[:3], B_continuous=B, dt=DT, input_limits_rad=LIMITS_RAD)
    with pytest.raises(InputError, match=r"`B_continuous` \(4,\) are inconsistent. Expected \(4, m\)"):
        ReferenceModel.from_plant(A_continuous=A, B_continuous=B[:, 0], dt=DT, input_limits_rad=LIMITS_RAD)
    ref = ReferenceModel.from_plant(A_continuous=A, B_continuous=B, dt=DT, input_limits_rad=LIMITS_RAD)
    with pytest.raises(InputError, match=r"`x_model` \(3,\) are inconsistent. Expected \(4,\)"):
        ref.step(np.zeros(3), np.zeros(2))
    with pytest.raises(InputError, match=r"`u_model` \(1,\) are inconsistent. Expected \(2,\)"):
        ref.step(np.zeros(4), np.zeros(1))


def test_bank_row_of_inputs_must_be_zero(lateral_continuous):
    A, B = lateral_continuous
    B = B.copy()
    B[3, 0] = 0.5
    with pytest.raises(InputError, match="phi"):
        ReferenceModel.from_plant(A_continuous=A, B_continuous=B, dt=DT, input_limits_rad=LIMITS_RAD)


def test_plant_without_dutch_roll_pair_needs_explicit_frequency(lateral_continuous):
    A, B = lateral_continuous
    A = np.diag([-3.0, -1.0, -0.5, -0.01])
    with pytest.raises(InputError, match="dutch_roll_frequency_rad_s"):
        ReferenceModel.from_plant(A_continuous=A, B_continuous=B, dt=DT, input_limits_rad=LIMITS_RAD)


def test_coordinated_design_is_the_default_and_reachable(lateral_continuous, lateral_discrete):
    # The default design everywhere: an LQR on the nominal plant with sideslip and yaw rate
    # penalised and the inputs weighted by the surfaces' travel (Bryson's rule).
    A, B = lateral_continuous
    Ad, Bd = lateral_discrete
    ref = ReferenceModel.from_plant(A_continuous=A, B_continuous=B, dt=DT, input_limits_rad=LIMITS_RAD)
    assert ref.feedback == "coordinated"
    np.testing.assert_allclose(ref.A, Ad - Bd @ ref.state_feedback, rtol=0, atol=1e-14)
    assert ref.unreachable_residual() < 1e-12
    wider = ReferenceModel.from_plant(A_continuous=A, B_continuous=B, dt=DT,
                                      input_limits_rad=(2 * LIMITS_RAD[0], 2 * LIMITS_RAD[1]))
    # More travel is cheaper surface: the design uses more of it, so its gain is larger.
    assert np.linalg.norm(wider.state_feedback) > np.linalg.norm(ref.state_feedback)


def test_unknown_feedback_kind(lateral_continuous):
    A, B = lateral_continuous
    with pytest.raises(InputError, match="feedback"):
        ReferenceModel.from_plant(A_continuous=A, B_continuous=B, dt=DT, input_limits_rad=LIMITS_RAD, feedback="hybrid")
