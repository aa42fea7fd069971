import dataclasses

import numpy as np
import pytest

from control_constants import DT, LIMITS_RAD
from flightid.control import (
    DEFAULT_STATE_WEIGHT,
    ControlError,
    ControllerGains,
    ModelFollowingController,
    ReferenceModel,
    lqr_gain,
)
from flightid.errors import InputError

STEPS = 60
#: Bryson's rule on the F-16's surface travel, for the controllers built without limits.
INPUT_WEIGHT = np.diag(1.0 / np.square(LIMITS_RAD))


def _pilot(k):
    """Aileron square wave, 5 deg, 0.4 Hz, cosine phase (docs/method.md sections 9 and 10)."""
    return np.array([np.deg2rad(5.0) * np.sign(np.cos(2 * np.pi * 0.4 * k * DT) + 1e-12), 0.0])


def _reachable_reference(A_p, B_p, rng):
    """A stable model A_p + B_p F, B_p G (F a stabilising LQR gain for random weights)."""
    F = -lqr_gain(A_p, B_p, Q=np.diag(rng.uniform(0.5, 50.0, 4)), R=np.eye(2))
    G = np.eye(2) + 0.2 * rng.standard_normal((2, 2))
    return ReferenceModel(A=A_p + B_p @ F, B=B_p @ G, dt=DT), F, G


def _fly(ctrl, gains, A_p, B_p, x_p, x_m):
    history = []
    for k in range(STEPS):
        u_m = _pilot(k)
        cmd = ctrl.command(gains, x_plant=x_p, x_model=x_m, u_model=u_m)
        history.append((x_p.copy(), x_m.copy(), u_m, cmd))
        x_p = A_p @ x_p + B_p @ cmd.u
        x_m = ctrl.reference.step(x_m, u_m)
    return history, x_p, x_m


def test_perfect_following_of_a_reachable_model(lateral_discrete):
    A_p, B_p = lateral_discrete
    ref, F, G = _reachable_reference(A_p, B_p, np.random.default_rng(4))
    ctrl = ModelFollowingController(reference=ref, input_limits_rad=None, input_weight=INPUT_WEIGHT)
    gains = ctrl.adapt(A_hat=A_p, B_hat=B_p)
    np.testing.assert_allclose(gains.feedforward_state, F, rtol=0, atol=1e-12)
    np.testing.assert_allclose(gains.feedforward_input, G, rtol=0, atol=1e-12)
    x0 = np.array([0.05, -0.02, 0.01, 0.1])
    history, x_p, x_m = _fly(ctrl, gains, A_p, B_p, x0.copy(), x0.copy())
    assert np.max(np.abs(x_m)) > 0.05  # the model moves
    for state_p, state_m, *_ in history:
        np.testing.assert_allclose(state_p, state_m, rtol=0, atol=1e-12)
    np.testing.assert_allclose(x_p, x_m, rtol=0, atol=1e-12)


def test_nominal_plant_follows_the_designed_reference_exactly(lateral_continuous, lateral_discrete):
    A, B = lateral_continuous
    A_p, B_p = lateral_discrete
    ref = ReferenceModel.from_plant(A_continuous=A, B_continuous=B, dt=DT, input_limits_rad=LIMITS_RAD)
    ctrl = ModelFollowingController(reference=ref, input_limits_rad=LIMITS_RAD)
    gains = ctrl.adapt(A_hat=A_p, B_hat=B_p)
    np.testing.assert_allclose(gains.feedforward_state, -ref.state_feedback, rtol=0, atol=1e-12)
    np.testing.assert_allclose(gains.feedforward_input, np.eye(2), rtol=0, atol=1e-12)
    history, x_p, x_m = _fly(ctrl, gains, A_p, B_p, np.zeros(4), np.zeros(4))
    assert not any(cmd.saturated.any() for *_, cmd in history)
    np.testing.assert_allclose(x_p, x_m, rtol=0, atol=1e-12)


def test_error_decays_as_closed_loop_matrix_for_reachable_model(lateral_discrete):
    A_p, B_p = lateral_discrete
    ref, _, _ = _reachable_reference(A_p, B_p, np.random.default_rng(7))
    ctrl = ModelFollowingController(reference=ref, input_limits_rad=None, input_weight=INPUT_WEIGHT)
    gains = ctrl.adapt(A_hat=A_p, B_hat=B_p)
    closed = A_p - B_p @ gains.feedback
    assert gains.closed_loop_spectral_radius == pytest.approx(np.max(np.abs(np.linalg.eigvals(closed))))
    assert gains.closed_loop_spectral_radius < 1.0
    x_m0 = np.array([0.05, -0.02, 0.01, 0.1])
    x_p0 = np.array([-0.03, 0.01, 0.0, -0.05])
    history, x_p, x_m = _fly(ctrl, gains, A_p, B_p, x_p0, x_m0)
    e0 = x_m0 - x_p0
    for k, (state_p, state_m, *_) in enumerate(history):
        np.testing.assert_allclose(state_m - state_p, np.linalg.matrix_power(closed, k) @ e0, atol=1e-12)
    assert np.linalg.norm(x_m - x_p) < 1e-3 * np.linalg.norm(e0)


def test_error_dynamics_on_the_reachable_part_of_an_unreachable_model(lateral_discrete):
    """e(k+1) = (A_p - B_p K) e(k) + (I - B_p B_p^+) [(A_m - A_p) x_m + B_m u_m]: the law removes
    every part of the model mismatch that B_p can reach; what is left is orthogonal to B_p."""
    A_p, B_p = lateral_discrete
    rng = np.random.default_rng(11)
    A_m = A_p + 0.05 * rng.standard_normal((4, 4))
    B_m = B_p + 0.05 * rng.standard_normal((4, 2))
    ref = ReferenceModel(A=A_m, B=B_m, dt=DT)
    ctrl = ModelFollowingController(reference=ref, input_limits_rad=None, input_weight=INPUT_WEIGHT)
    gains = ctrl.adapt(A_hat=A_p, B_hat=B_p)
    closed = A_p - B_p @ gains.feedback
    projector = np.eye(4) - B_p @ np.linalg.solve(B_p.T @ B_p, B_p.T)
    x_p, x_m = np.zeros(4), np.array([0.05, 0.0, 0.01, 0.0])
    largest = 0.0
    for k in range(STEPS):
        u_m = _pilot(k)
        e = x_m - x_p
        unreachable = projector @ ((A_m - A_p) @ x_m + B_m @ u_m)
        u = ctrl.command(gains, x_plant=x_p, x_model=x_m, u_model=u_m).u
        x_p, x_m = A_p @ x_p + B_p @ u, A_m @ x_m + B_m @ u_m
        residual = (x_m - x_p) - closed @ e
        np.testing.assert_allclose(residual, unreachable, atol=1e-12)
        np.testing.assert_allclose(B_p.T @ residual, 0.0, atol=1e-12)
        np.testing.assert_allclose(residual, projector @ residual, atol=1e-12)
        largest = max(largest, float(np.linalg.norm(unreachable)))
    assert largest > 1e-4  # the model really is out of reach: the check above is not vacuous


def test_command_is_feedforward_plus_positive_feedback(lateral_discrete, lateral_continuous):
    A, B = lateral_continuous
    A_p, B_p = lateral_discrete
    ctrl = ModelFollowingController(
        reference=ReferenceModel.from_plant(A_continuous=A, B_continuous=B, dt=DT, input_limits_rad=LIMITS_RAD),
        input_limits_rad=LIMITS_RAD,
    )
    gains = ctrl.adapt(A_hat=A_p, B_hat=B_p)
    x_p, x_m, u_m = np.array([0.01, 0.0, 0.0, 0.02]), np.array([0.02, 0.01, 0.0, 0.0]), np.array([0.01, 0.0])
    cmd = ctrl.command(gains, x_plant=x_p, x_model=x_m, u_model=u_m)
    u_1 = gains.feedforward_state @ x_m + gains.feedforward_input @ u_m
    u_2 = gains.feedback @ (x_m - x_p)
    np.testing.assert_allclose(cmd.u_feedforward, u_1, atol=1e-15)
    np.testing.assert_allclose(cmd.u_feedback, u_2, atol=1e-15)
    np.testing.assert_allclose(cmd.u, u_1 + u_2, atol=1e-15)
    assert not cmd.saturated.any()


def test_saturation_clips_and_flags(lateral_continuous, lateral_discrete):
    A, B = lateral_continuous
    A_p, B_p = lateral_discrete
    ctrl = ModelFollowingController(
        reference=ReferenceModel.from_plant(A_continuous=A, B_continuous=B, dt=DT, input_limits_rad=LIMITS_RAD),
        input_limits_rad=LIMITS_RAD,
    )
    assert ctrl.input_limits_rad == pytest.approx(np.deg2rad([21.5, 30.0]))
    gains = ctrl.adapt(A_hat=A_p, B_hat=B_p)
    # a large roll-rate error drives the aileron far past its limit, the rudder not
    cmd = ctrl.command(gains, x_plant=np.zeros(4), x_model=np.zeros(4), u_model=np.array([2.0, 0.0]))
    assert cmd.u_unsaturated[0] > np.deg2rad(21.5)
    assert cmd.u[0] == pytest.approx(np.deg2rad(21.5), abs=0)
    np.testing.assert_array_equal(cmd.saturated, [True, abs(cmd.u_unsaturated[1]) > np.deg2rad(30.0)])
    cmd = ctrl.command(gains, x_plant=np.zeros(4), x_model=np.zeros(4), u_model=np.array([-2.0, -2.0]))
    np.testing.assert_allclose(cmd.u, -np.deg2rad([21.5, 30.0]), atol=0)
    np.testing.assert_array_equal(cmd.saturated, [True, True])
    np.testing.assert_allclose(cmd.u_unsaturated, cmd.u_feedforward + cmd.u_feedback, atol=1e-15)


@pytest.fixture
def controller_and_gains(lateral_continuous, lateral_discrete):
    A, B = lateral_continuous
    A_p, B_p = lateral_discrete
    ctrl = ModelFollowingController(
        reference=ReferenceModel.from_plant(A_continuous=A, B_continuous=B, dt=DT, input_limits_rad=LIMITS_RAD),
        input_limits_rad=LIMITS_RAD,
    )
    return ctrl, ctrl.adapt(A_hat=A_p, B_hat=B_p)


def test_ill_conditioned_b_hat_keeps_previous_gains(controller_and_gains, lateral_discrete):
    ctrl, good = controller_and_gains
    A_p, B_p = lateral_discrete
    parallel = np.column_stack([B_p[:, 0], B_p[:, 0] * (1.0 + 1e-6)])
    assert np.linalg.cond(parallel.T @ parallel) > ctrl.condition_limit
    kept = ctrl.adapt(A_hat=A_p, B_hat=parallel, previous=good)
    assert kept.kept_previous
    assert "ill-conditioned" in kept.reason
    np.testing.assert_array_equal(kept.feedback, good.feedback)
    np.testing.assert_array_equal(kept.feedforward_state, good.feedforward_state)
    np.testing.assert_array_equal(kept.B_p, good.B_p)
    assert not good.kept_previous and good.reason is None
    with pytest.raises(ControlError, match="ill-conditioned"):
        ctrl.adapt(A_hat=A_p, B_hat=parallel)
    # the next good estimate is used again
    fresh = ctrl.adapt(A_hat=A_p, B_hat=B_p, previous=kept)
    assert not fresh.kept_previous and fresh.reason is None


def test_unstabilisable_estimate_keeps_previous_gains(controller_and_gains, lateral_discrete):
    ctrl, good = controller_and_gains
    A_p, B_p = lateral_discrete
    # an unstable bank mode decoupled from both surfaces
    A_bad = A_p.copy()
    A_bad[3] = [0.0, 0.0, 0.0, 1.05]
    A_bad[:3, 3] = 0.0
    B_bad = B_p.copy()
    B_bad[3] = 0.0
    kept = ctrl.adapt(A_hat=A_bad, B_hat=B_bad, previous=good)
    assert kept.kept_previous
    assert "not stabilisable" in kept.reason
    np.testing.assert_array_equal(kept.feedback, good.feedback)
    with pytest.raises(ControlError, match="not stabilisable"):
        ctrl.adapt(A_hat=A_bad, B_hat=B_bad)


def test_non_finite_estimate_keeps_previous_gains(controller_and_gains, lateral_discrete):
    ctrl, good = controller_and_gains
    A_p, B_p = lateral_discrete
    A_nan = A_p.copy()
    A_nan[0, 2] = np.nan
    kept = ctrl.adapt(A_hat=A_nan, B_hat=B_p, previous=good)
    assert kept.kept_previous and "non-finite" in kept.reason


def test_reversed_surface_keeps_previous_gains(lateral_continuous, lateral_discrete):
    A, B = lateral_continuous
    A_p, B_p = lateral_discrete
    signs = np.zeros_like(B_p)
    signs[0, 0], signs[2, 1] = np.sign(B_p[0, 0]), np.sign(B_p[2, 1])     # aileron -> p, rudder -> beta
    ctrl = ModelFollowingController(
        reference=ReferenceModel.from_plant(A_continuous=A, B_continuous=B, dt=DT, input_limits_rad=LIMITS_RAD),
        input_limits_rad=LIMITS_RAD, effectiveness_signs=signs)
    good = ctrl.adapt(A_hat=A_p, B_hat=B_p)
    reversed_rudder = B_p.copy()
    reversed_rudder[2, 1] *= -1.0
    kept = ctrl.adapt(A_hat=A_p, B_hat=reversed_rudder, previous=good)
    assert kept.kept_previous and "B_hat[2, 1]" in kept.reason
    np.testing.assert_array_equal(kept.feedback, good.feedback)
    # without the signs the same estimate is designed on
    unguarded = ModelFollowingController(reference=ctrl.reference, input_limits_rad=LIMITS_RAD)
    assert not unguarded.adapt(A_hat=A_p, B_hat=reversed_rudder, previous=good).kept_previous
    with pytest.raises(InputError, match="effectiveness_signs"):
        ModelFollowingController(reference=ctrl.reference, input_limits_rad=LIMITS_RAD,
                                 effectiveness_signs=2 * signs)


def test_gains_and_commands_are_values(controller_and_gains):
    ctrl, gains = controller_and_gains
    with pytest.raises(dataclasses.FrozenInstanceError):
        gains.feedback = np.zeros((2, 4))
    with pytest.raises(ValueError):
        gains.feedback[0, 0] = 1.0
    cmd = ctrl.command(gains, x_plant=np.zeros(4), x_model=np.zeros(4), u_model=np.zeros(2))
    with pytest.raises(ValueError):
        cmd.u[0] = 1.0
    assert isinstance(gains, ControllerGains)


def test_default_weights_are_brysons_rule(controller_and_gains, lateral_discrete):
    ctrl, gains = controller_and_gains
    np.testing.assert_allclose(
        np.diag(DEFAULT_STATE_WEIGHT), 1.0 / np.deg2rad([10.0, 5.0, 2.0, 10.0]) ** 2, rtol=1e-12
    )
    # The input weight comes from the surface limits the controller is given (the aircraft's).
    np.testing.assert_allclose(np.diag(ctrl.input_weight), 1.0 / np.asarray(LIMITS_RAD) ** 2, rtol=1e-12)
    np.testing.assert_array_equal(ctrl.state_weight, DEFAULT_STATE_WEIGHT)
    A_p, B_p = lateral_discrete
    K = lqr_gain(A_p, B_p, Q=DEFAULT_STATE_WEIGHT, R=INPUT_WEIGHT)
    np.testing.assert_allclose(gains.feedback, K, rtol=1e-12, atol=1e-14)


def test_shape_errors_name_argument_shape_and_expectation(controller_and_gains, lateral_discrete):
    ctrl, gains = controller_and_gains
    A_p, B_p = lateral_discrete
    with pytest.raises(InputError, match=r"`A_hat` \(3, 4\) are inconsistent. Expected \(4, 4\)"):
        ctrl.adapt(A_hat=A_p[:3], B_hat=B_p)
    with pytest.raises(InputError, match=r"`B_hat` \(4, 3\) are inconsistent. Expected \(4, 2\)"):
        ctrl.adapt(A_hat=A_p, B_hat=np.zeros((4, 3)))
    with pytest.raises(InputError, match=r"`x_plant` \(5,\) are inconsistent. Expected \(4,\)"):
        ctrl.command(gains, x_plant=np.zeros(5), x_model=np.zeros(4), u_model=np.zeros(2))
    with pytest.raises(InputError, match=r"`x_model` \(4, 1\) are inconsistent. Expected \(4,\)"):
        ctrl.command(gains, x_plant=np.zeros(4), x_model=np.zeros((4, 1)), u_model=np.zeros(2))
    with pytest.raises(InputError, match=r"`u_model` \(3,\) are inconsistent. Expected \(2,\)"):
        ctrl.command(gains, x_plant=np.zeros(4), x_model=np.zeros(4), u_model=np.zeros(3))
    with pytest.raises(InputError, match=r"`state_weight` \(2, 2\) are inconsistent. Expected \(4, 4\)"):
        ModelFollowingController(reference=ctrl.reference, input_limits_rad=LIMITS_RAD, state_weight=np.eye(2))
    with pytest.raises(InputError, match=r"`input_limits_rad` \(3,\) are inconsistent. Expected \(2,\)"):
        ModelFollowingController(reference=ctrl.reference, input_limits_rad=(0.1, 0.2, 0.3))
    with pytest.raises(InputError, match="input_weight"):
        ModelFollowingController(reference=ctrl.reference, input_limits_rad=None)


def test_a_nan_state_gives_a_nan_command_not_a_full_deflection(controller_and_gains):
    # Clipping must not turn a lost state into a plausible (saturated) command.
    ctrl, gains = controller_and_gains
    cmd = ctrl.command(gains, x_plant=np.zeros(4), x_model=np.zeros(4), u_model=np.zeros(2), check_inputs=False)
    assert np.all(np.isfinite(cmd.u))
    cmd = ctrl.command(gains, x_plant=np.array([np.nan, 0, 0, 0]), x_model=np.zeros(4), u_model=np.zeros(2),
                       check_inputs=False)
    assert np.all(np.isnan(cmd.u)) and cmd.saturated.all()
