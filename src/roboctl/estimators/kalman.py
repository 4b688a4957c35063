"""Joint velocity from encoder positions by a steady-state Kalman filter."""

from __future__ import annotations

import enum
import math

import numpy as np
import scipy.linalg

from roboctl.capability import Capability
from roboctl.types import FloatArray, RobotState, SensorReading


class KalmanModel(enum.Enum):
    """Kinematic model of each joint inside the filter."""

    CONSTANT_VELOCITY = 2
    """State (q, q̇), driven by white acceleration noise."""
    CONSTANT_ACCELERATION = 3
    """State (q, q̇, q̈), driven by white jerk noise."""


class KalmanVelocityEstimator:
    """Per-joint Kalman filter on encoder positions, at its steady-state gain.

    Every joint shares one kinematic model, sampling period and noise levels, so one
    steady-state gain (from the discrete algebraic Riccati equation) serves all joints and an
    update is two small matrix products, vectorised over joints. The steady-state filter
    equals the time-varying one once its covariance has converged (a few tens of samples).
    The F/T reading, if any, passes through unchanged.

    Args:
        control_period: Time between readings Δt [s].
        model: Constant velocity or constant acceleration.
        process_noise: Power spectral density of the white noise driving the model's highest
            derivative: [rad²/s³] (acceleration) for constant velocity, [rad²/s⁵] (jerk) for
            constant acceleration. Larger tracks faster, smaller smooths more; the default
            (100 rad²/s⁵ against a 2^16-count encoder) gives the filter a bandwidth of about
            ``(q / σ²)^(1/6) ≈ 70 rad/s``, ample for arm motion.
        measurement_noise_std: Standard deviation of the position measurement [rad]; for an
            encoder of quantum Δ with noise σ, ``sqrt(Δ²/12 + σ²)`` (see
            :meth:`measurement_noise_for_encoder`); the default is a 2^16-count encoder.
    """

    provides: Capability = Capability.NONE

    def __init__(
        self,
        control_period: float,
        *,
        model: KalmanModel = KalmanModel.CONSTANT_ACCELERATION,
        process_noise: float = 1e2,
        measurement_noise_std: float = 2.8e-5,
    ) -> None:
        for name, value in (
            ("control_period", control_period),
            ("process_noise", process_noise),
            ("measurement_noise_std", measurement_noise_std),
        ):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value}")
        dt = float(control_period)
        self.control_period = dt
        self.model = model
        F, Q = _discrete_model(model, dt, process_noise)
        H = np.zeros((1, model.value))
        H[0, 0] = 1.0
        R = np.array([[measurement_noise_std**2]])
        P = scipy.linalg.solve_discrete_are(F.T, H.T, Q, R)  # a-priori covariance
        self.gain: FloatArray = (P @ H.T / (H @ P @ H.T + R)).ravel()
        self.transition: FloatArray = F
        self._x: FloatArray | None = None

    @staticmethod
    def measurement_noise_for_encoder(counts_per_rev: float, noise_std: float = 0.0) -> float:
        """``sqrt(Δ²/12 + σ²)`` [rad]: uniform quantisation error plus Gaussian noise."""
        quantum = 2 * math.pi / counts_per_rev
        return math.sqrt(quantum**2 / 12 + noise_std**2)

    def reset(self, reading: SensorReading) -> RobotState:
        """Start at the measured positions, at rest."""
        self._x = np.zeros((self.model.value, reading.q.size))
        self._x[0] = reading.q
        return RobotState(
            t=reading.t, q=reading.q, v=np.zeros(reading.q.size), wrench=reading.wrench
        )

    def update(self, reading: SensorReading) -> RobotState:
        """Predict one period ahead, correct with the new encoder reading."""
        if self._x is None:
            return self.reset(reading)
        x = self.transition @ self._x
        x += np.multiply.outer(self.gain, reading.q - x[0])
        self._x = x
        # The filtered position is smoother than the encoder's, but the controller keeps the
        # measured one: position quantisation is small; velocity noise is what hurts.
        return RobotState(t=reading.t, q=reading.q, v=x[1].copy(), wrench=reading.wrench)


def _discrete_model(
    model: KalmanModel, dt: float, spectral_density: float
) -> tuple[FloatArray, FloatArray]:
    """Transition F and process covariance Q of a white-noise-driven integrator chain."""
    if model is KalmanModel.CONSTANT_VELOCITY:
        F = np.array([[1.0, dt], [0.0, 1.0]])
        Q = np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    else:
        F = np.array([[1.0, dt, dt**2 / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        Q = np.array(
            [
                [dt**5 / 20, dt**4 / 8, dt**3 / 6],
                [dt**4 / 8, dt**3 / 3, dt**2 / 2],
                [dt**3 / 6, dt**2 / 2, dt],
            ]
        )
    return F, spectral_density * Q
