"""A learned residual of the rigid-body model: ``τ_measured − τ_model(q, q̇, q̈)``.

What the rigid-body model misses (friction, a payload, mis-estimated inertias) is a smooth
function of the state. It is fitted here by ridge regression on random Fourier features
(Rahimi & Recht, 2007) plus an affine part: with ``z`` the inputs standardised by the training
data's mean and spread,

``r(z) = θᵀ [1, z, √(2/D) cos(Ω z + b)]``,   ``Ω ~ N(0, 1/ℓ²)``, ``b ~ U(0, 2π)``,

which approximates a Gaussian-kernel ridge regression of length scale ``ℓ`` (in standard
deviations) with ``D`` features. The affine part captures viscous friction and anything else
linear exactly; the cosines capture the rest (gravity errors vary like ``sin q``). Only NumPy:
no training loop, one linear solve.

The inputs are ``(q, q̇)`` or ``(q, q̇, q̈)`` (:class:`ResidualInputs`). A model predictive
controller needs the former: its forward dynamics ``q̈ = M⁻¹ (τ − h − r(q, q̇))`` would
otherwise be implicit in ``q̈``.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from roboctl.errors import DimensionMismatch
from roboctl.learning.identification import JointMotionSamples
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray


class ResidualInputs(enum.Enum):
    """What the residual is a function of."""

    STATE = "state"
    """``(q, q̇)``: usable inside a model's forward dynamics (MPC)."""
    STATE_AND_ACCELERATION = "state_and_acceleration"
    """``(q, q̇, q̈)``: also captures inertia errors; for torque prediction."""


@dataclass(frozen=True, kw_only=True)
class ResidualSettings:
    """How the residual regression is set up.

    Attributes:
        features: Number ``D`` of random Fourier features (0 keeps the affine part only).
        length_scale: Kernel length scale ``ℓ`` in standard deviations of the inputs.
        ridge: Ridge weight ``λ`` per sample on ``‖θ‖²``, relative to unit-variance features.
        inputs: ``(q, q̇)`` or ``(q, q̇, q̈)``.
        seed: Seed of the random frequencies and phases.
    """

    features: int = 200
    length_scale: float = 2.0
    ridge: float = 1e-6
    inputs: ResidualInputs = ResidualInputs.STATE
    seed: int = 0

    def __post_init__(self) -> None:
        if not (isinstance(self.features, int) and self.features >= 0):
            raise ValueError(f"features must be a non-negative integer, got {self.features!r}")
        if not (math.isfinite(self.length_scale) and self.length_scale > 0):
            raise ValueError(f"length_scale must be positive, got {self.length_scale}")
        if not (math.isfinite(self.ridge) and self.ridge >= 0):
            raise ValueError(f"ridge must be non-negative, got {self.ridge}")


class ResidualDynamicsModel:
    """Joint torques [N·m] a rigid-body model misses, learned from logged motion.

    Build with :meth:`fit`. ``predict`` gives ``r`` so that ``τ ≈ τ_model + r``.

    Args:
        dof: Number of joints.
        settings: The regression set-up.
        mean: Input means (m,), m = 2n or 3n.
        spread: Input standard deviations (m,), positive.
        frequencies: ``Ω`` (D, m), in standardised units.
        phases: ``b`` (D,) [rad].
        weights: ``θ`` (1 + m + D, n).
    """

    def __init__(
        self,
        dof: int,
        settings: ResidualSettings,
        *,
        mean: FloatArray,
        spread: FloatArray,
        frequencies: FloatArray,
        phases: FloatArray,
        weights: FloatArray,
    ) -> None:
        blocks = 2 if settings.inputs is ResidualInputs.STATE else 3
        m = blocks * dof
        for name, value, shape in (
            ("mean", mean, (m,)),
            ("spread", spread, (m,)),
            ("frequencies", frequencies, (settings.features, m)),
            ("phases", phases, (settings.features,)),
            ("weights", weights, (1 + m + settings.features, dof)),
        ):
            if np.shape(value) != shape:
                raise DimensionMismatch(name, shape, np.shape(value))
        self.dof = dof
        self.settings = settings
        self.mean = np.asarray(mean, dtype=float)
        self.spread = np.asarray(spread, dtype=float)
        self.frequencies = np.asarray(frequencies, dtype=float)
        self.phases = np.asarray(phases, dtype=float)
        self.weights = np.asarray(weights, dtype=float)
        self._amplitude = math.sqrt(2.0 / settings.features) if settings.features else 0.0
        # Chain rule through the standardisation, precomputed for the Jacobian.
        self._frequencies_raw = self.frequencies / self.spread
        self._phases_raw = self.phases - self.frequencies @ (self.mean / self.spread)
        self._linear_raw = self.weights[1 : 1 + m] / self.spread[:, None]  # (m, n)
        self._cosine_weights = self.weights[1 + m :]  # (D, n)

    @property
    def uses_acceleration(self) -> bool:
        """Whether the residual depends on ``q̈`` (then it cannot sit inside an MPC model)."""
        return self.settings.inputs is ResidualInputs.STATE_AND_ACCELERATION

    @classmethod
    def fit(
        cls,
        model: RobotModel,
        samples: JointMotionSamples,
        settings: ResidualSettings | None = None,
    ) -> ResidualDynamicsModel:
        """Fit ``r ≈ τ − model.inverse_dynamics(q, q̇, q̈)`` on the samples.

        Args:
            model: The rigid-body model whose error is learned (nominal or identified); its
                friction law is not subtracted, so the residual learns friction too.
            samples: Motion and applied torques (see :class:`JointMotionSamples`).
            settings: Regression set-up (defaults when omitted).

        Raises:
            DimensionMismatch: If the sample arrays are not all (N, n).
            ValueError: If there are fewer samples than unknowns per joint.
        """
        settings = settings or ResidualSettings()
        n = model.dof
        q, v, a, tau = (np.asarray(x, dtype=float) for x in samples)
        for name, x in zip(JointMotionSamples._fields, (q, v, a, tau), strict=True):
            if x.ndim != 2 or x.shape[1] != n or x.shape[0] != q.shape[0]:
                raise DimensionMismatch(f"samples.{name}", (q.shape[0], n), x.shape)
        target = tau - np.array(
            [model.inverse_dynamics(*x) for x in zip(q, v, a, strict=True)]
        ).reshape(-1, n)
        inputs = _stack_inputs(settings.inputs, q, v, a)
        m = inputs.shape[1]
        unknowns = 1 + m + settings.features
        if inputs.shape[0] < unknowns:
            raise ValueError(
                f"{inputs.shape[0]} samples for {unknowns} weights per joint; log more samples "
                "or use fewer features"
            )
        mean = inputs.mean(axis=0)
        spread = inputs.std(axis=0)
        # A joint that never moved gives a constant input; any positive spread keeps it inert.
        spread = np.where(spread > 0, spread, 1.0)
        rng = np.random.default_rng(settings.seed)
        frequencies = rng.standard_normal((settings.features, m)) / settings.length_scale
        phases = rng.uniform(0.0, 2.0 * np.pi, settings.features)
        untrained = cls(
            n,
            settings,
            mean=mean,
            spread=spread,
            frequencies=frequencies,
            phases=phases,
            weights=np.zeros((unknowns, n)),
        )
        Phi = untrained._features(inputs)
        # Ridge as least squares on [Φ; √(λN) I]: the normal equations would square Φ's
        # condition number (1e4 on a short excitation, where q and q̇ are nearly collinear).
        damping = np.sqrt(settings.ridge * inputs.shape[0]) * np.eye(unknowns)
        weights = scipy.linalg.lstsq(
            np.vstack([Phi, damping]), np.vstack([target, np.zeros((unknowns, n))])
        )[0]
        return cls(
            n,
            settings,
            mean=mean,
            spread=spread,
            frequencies=frequencies,
            phases=phases,
            weights=weights,
        )

    def _features(self, inputs: FloatArray) -> FloatArray:
        """``[1, z, √(2/D) cos(Ω z + b)]`` (N, 1 + m + D) of raw inputs (N, m)."""
        z = (inputs - self.mean) / self.spread
        cosines = self._amplitude * np.cos(z @ self.frequencies.T + self.phases)
        return np.hstack([np.ones((z.shape[0], 1)), z, cosines])

    def predict_batch(
        self, q: FloatArray, v: FloatArray, a: FloatArray | None = None
    ) -> FloatArray:
        """Residual torques [N·m] (N, n) at stacked states (N, n).

        Args:
            q: Joint positions [rad].
            v: Joint velocities [rad/s].
            a: Joint accelerations [rad/s²]; required when the residual uses them.
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        v = np.atleast_2d(np.asarray(v, dtype=float))
        if self.uses_acceleration and a is None:
            raise ValueError("this residual depends on q̈; pass the accelerations a")
        acc = None if a is None else np.atleast_2d(np.asarray(a, dtype=float))
        for name, x in (("q", q), ("v", v), ("a", acc)):
            if x is not None and x.shape[1:] != (self.dof,):
                raise DimensionMismatch(name, (q.shape[0], self.dof), x.shape)
        inputs = _stack_inputs(self.settings.inputs, q, v, acc)
        result: FloatArray = self._features(inputs) @ self.weights
        return result

    def predict(self, q: FloatArray, v: FloatArray, a: FloatArray | None = None) -> FloatArray:
        """Residual torque [N·m] (n,) at one state (see :meth:`predict_batch`)."""
        result: FloatArray = self.predict_batch(q, v, a)[0]
        return result

    def torque_and_jacobians(
        self, q: FloatArray, v: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``r(q, q̇)`` [N·m] (n,) with ``∂r/∂q`` [N·m/rad] and ``∂r/∂q̇`` [N·m·s/rad] (n, n):
        what a model predictive controller linearises (a state-only residual).

        Raises:
            ValueError: If the residual depends on ``q̈``.
        """
        if self.uses_acceleration:
            raise ValueError(
                "an MPC model needs a residual of (q, q̇) only; fit with ResidualInputs.STATE"
            )
        n = self.dof
        x = np.concatenate([q, v])
        argument = self._frequencies_raw @ x + self._phases_raw
        cosines = self._amplitude * np.cos(argument)
        z = (x - self.mean) / self.spread
        r = self.weights[0] + z @ self.weights[1 : 1 + 2 * n] + cosines @ self._cosine_weights
        # d/dx of √(2/D) cos(Ω_raw x + b') is −√(2/D) sin(·) Ω_raw.
        sines = -self._amplitude * np.sin(argument)
        jacobian = self._linear_raw.T + (self._cosine_weights.T * sines) @ self._frequencies_raw
        return r, jacobian[:, :n], jacobian[:, n:]

    def __repr__(self) -> str:
        return (
            f"ResidualDynamicsModel(dof={self.dof}, features={self.settings.features}, "
            f"inputs={self.settings.inputs.value})"
        )


def _stack_inputs(
    inputs: ResidualInputs, q: FloatArray, v: FloatArray, a: FloatArray | None
) -> FloatArray:
    if inputs is ResidualInputs.STATE or a is None:
        return np.hstack([q, v])
    return np.hstack([q, v, a])
