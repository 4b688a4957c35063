"""Joint velocity from quantised encoders on the realistic Panda plant."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from roboctl.controllers import PDGains, PDGravityController
from roboctl.estimators import (
    ButterworthFilter,
    FilteredDifferenceEstimator,
    FiniteDifferenceEstimator,
    KalmanModel,
    KalmanVelocityEstimator,
)
from roboctl.models import robot_description
from roboctl.plants import JointSensors, MujocoPlant
from roboctl.runtime import RunLog, simulate
from roboctl.trajectories import QuinticTrajectory
from roboctl.types import SensorReading

COUNTS = 2**16
PERIOD = 1e-3


def panda_loop(estimator=None) -> RunLog:
    """PD + gravity on MuJoCo with Gaz friction and 2^16-count encoders, default motion."""
    description = robot_description("panda")
    model = description.build_model()
    # The registry's default move: home ± 0.25 rad, signs alternating joint by joint.
    target = model.home + 0.25 * np.resize([1.0, -1.0], model.dof)
    reference = QuinticTrajectory(model.home, target, duration=2.5)
    plant = MujocoPlant(
        description, friction=description.friction, sensors=JointSensors.from_counts(COUNTS)
    )
    controller = PDGravityController(model, PDGains.critically_damped(model))
    return simulate(plant, controller, reference, duration=5.0, estimator=estimator)


@pytest.fixture(scope="module")
def true_velocity_loop() -> RunLog:
    return panda_loop()


def rms_velocity_error(estimator, log: RunLog) -> float:
    """Run ``estimator`` over the encoder readings of ``log``; RMS error against truth."""
    readings = [
        SensorReading(t=t, q=q, v=np.zeros_like(q), tau_applied=tau)
        for t, q, tau in zip(log.t, log.q_measured, log.tau_applied, strict=True)
    ]
    estimates = [estimator.reset(readings[0]).v] + [estimator.update(r).v for r in readings[1:]]
    return float(np.sqrt(np.mean((np.array(estimates) - log.v) ** 2)))


def kalman() -> KalmanVelocityEstimator:
    sigma = KalmanVelocityEstimator.measurement_noise_for_encoder(COUNTS)
    return KalmanVelocityEstimator(PERIOD, measurement_noise_std=sigma)


def test_filters_beat_raw_differences_on_quantised_encoders(true_velocity_loop):
    # Same encoder stream for all three. Raw differences carry ±Δ/Δt ≈ ±0.1 rad/s of
    # quantisation noise; the issue asks for 5× (Kalman) and 3× (Butterworth) less.
    raw = rms_velocity_error(FiniteDifferenceEstimator(PERIOD), true_velocity_loop)
    butterworth = rms_velocity_error(FilteredDifferenceEstimator(PERIOD), true_velocity_loop)
    kalman_error = rms_velocity_error(kalman(), true_velocity_loop)
    assert raw > 0.01  # the quantisation noise is really there
    assert kalman_error < raw / 5
    assert butterworth < raw / 3


@pytest.mark.parametrize("make", [kalman, lambda: FilteredDifferenceEstimator(PERIOD)])
def test_pd_gravity_on_estimated_velocity_tracks_nearly_as_well(true_velocity_loop, make):
    estimated = panda_loop(make())
    reference_rms = np.sqrt(np.mean(true_velocity_loop.joint_error**2))
    assert np.sqrt(np.mean(estimated.joint_error**2)) < 2 * reference_rms
    # The log keeps the truth next to what the controller used.
    assert np.abs(estimated.v_estimated - estimated.v).max() > 0
    assert estimated.metadata["estimator"] == type(make()).__name__


def test_finite_difference_is_exact_on_a_ramp():
    estimator = FiniteDifferenceEstimator(PERIOD)
    estimator.reset(SensorReading(0.0, np.zeros(2), np.zeros(2), np.zeros(2)))
    state = estimator.update(SensorReading(1e-3, np.array([1e-3, -2e-3]), np.zeros(2), np.zeros(2)))
    np.testing.assert_allclose(state.v, [1.0, -2.0])


@pytest.mark.parametrize("model", list(KalmanModel))
def test_kalman_tracks_a_constant_velocity_without_bias(model):
    # A noiseless ramp is in both models' span: after convergence the estimate is exact.
    estimator = KalmanVelocityEstimator(PERIOD, model=model, process_noise=1.0)
    speed = np.array([0.3, -0.7, 1.2])
    estimator.reset(SensorReading(0.0, np.zeros(3), np.zeros(3), np.zeros(3)))
    for k in range(1, 3000):
        state = estimator.update(
            SensorReading(k * PERIOD, speed * k * PERIOD, np.zeros(3), np.zeros(3))
        )
    np.testing.assert_allclose(state.v, speed, rtol=1e-6)


def test_kalman_steady_state_gain_equals_the_converged_time_varying_filter():
    estimator = KalmanVelocityEstimator(PERIOD, model=KalmanModel.CONSTANT_VELOCITY)
    # Discrete white-acceleration model, written out independently of the implementation.
    F = np.array([[1.0, PERIOD], [0.0, 1.0]])
    Q = 1e2 * np.array([[PERIOD**3 / 3, PERIOD**2 / 2], [PERIOD**2 / 2, PERIOD]])
    H = np.array([[1.0, 0.0]])
    R = np.array([[2.8e-5**2]])
    P = np.eye(2)
    for _ in range(5000):  # Riccati recursion of the predicted covariance
        K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
        P = F @ (np.eye(2) - K @ H) @ P @ F.T + Q
    K = (P @ H.T @ np.linalg.inv(H @ P @ H.T + R)).ravel()
    np.testing.assert_allclose(estimator.gain, K, rtol=1e-8)


def test_streaming_butterworth_equals_scipy_sosfilt(rng):
    signal = rng.normal(size=(500, 4))
    stream = ButterworthFilter(30.0, 1000.0, channels=4, order=4)
    first = stream.reset(signal[0])
    out = np.array([first] + [stream.update(x).copy() for x in signal[1:]])
    zi = scipy.signal.sosfilt_zi(stream.sos)[:, :, None] * signal[0][None, None, :]
    expected, _ = scipy.signal.sosfilt(stream.sos, signal, axis=0, zi=zi)
    np.testing.assert_allclose(out[1:], expected[1:], atol=1e-12)


def test_butterworth_rejects_a_cutoff_above_nyquist():
    with pytest.raises(ValueError, match="Nyquist"):
        ButterworthFilter(600.0, 1000.0, channels=1)
