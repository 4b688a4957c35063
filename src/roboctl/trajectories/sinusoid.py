"""A sinusoid per joint, for frequency-response and tracking tests."""

from __future__ import annotations

import math

import numpy as np

from roboctl._validation import ArrayLike, broadcast_vector
from roboctl.capability import Capability
from roboctl.models.limits import JointLimits
from roboctl.trajectories._arguments import joint_vector
from roboctl.trajectories._limit_check import Extremes, check_dof, check_extremes
from roboctl.types import FloatArray, JointReference


class SinusoidTrajectory:
    """``q_j(t) = q0_j + A_j sin(2π f_j t + φ_j)`` [rad] for every joint ``j``.

    Periodic, and defined for every ``t`` (negative times included): it never holds a pose, so
    :attr:`duration` is ``inf``. Start the robot at ``sample(0.0)``; its velocity there is
    ``2π f A cos φ``, zero only for ``φ = ±π/2``.

    Args:
        q0: Centre positions [rad].
        amplitude: Amplitudes ``A`` [rad] (a scalar applies to every joint).
        frequency: Frequencies ``f`` [Hz], non-negative (a scalar applies to every joint).
        phase: Phases ``φ`` [rad] at ``t = 0``.
        limits: Joint limits to enforce; ``None`` leaves the motion unchecked.

    Raises:
        TrajectoryLimitViolation: If the motion breaks a joint limit. Exact: over a period
            every phase occurs, so the extremes are ``q0 ± |A|``, ``±|A| ω`` and ``±|A| ω²``.
    """

    #: What the trajectory gives a controller: a joint reference every tick.
    provides: Capability = Capability.JOINT_REFERENCE

    def __init__(
        self,
        q0: ArrayLike,
        amplitude: ArrayLike,
        frequency: ArrayLike,
        phase: ArrayLike = 0.0,
        *,
        limits: JointLimits | None = None,
    ) -> None:
        self.q0 = joint_vector("q0", q0)
        n = self.q0.size
        self.amplitude = broadcast_vector("amplitude", amplitude, n).copy()
        self.frequency = broadcast_vector("frequency", frequency, n).copy()
        self.phase = broadcast_vector("phase", phase, n).copy()
        if (self.frequency < 0).any():
            raise ValueError(
                f"frequency must be non-negative [Hz], got {self.frequency.tolist()}; "
                "flip the sign of the amplitude or shift the phase instead"
            )
        omega = 2.0 * math.pi * self.frequency
        self._omega = omega
        # q, v and a are one sine each, of phases φ, φ + π/2 and φ + π:
        # [q; v; a] = offset + gain · sin(ω t + shift), a single ufunc call on a 3n-vector.
        self._rate = np.concatenate((omega, omega, omega))
        self._shift = np.concatenate((self.phase, self.phase + 0.5 * math.pi, self.phase + math.pi))
        self._gain = np.concatenate(
            (self.amplitude, self.amplitude * omega, self.amplitude * omega**2)
        )
        self._offset = np.concatenate((self.q0, np.zeros(2 * n)))
        self._n = n
        if limits is not None:
            check_dof(limits, n)
            check_extremes(
                limits,
                self.extremes(0),
                self.extremes(1),
                self.extremes(2),
                "lower the amplitude or the frequency",
            )

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self._n

    @property
    def duration(self) -> float:
        """``inf``: the reference is periodic and never settles."""
        return math.inf

    def sample(self, t: float) -> JointReference:
        """Reference at time ``t`` [s]."""
        r = self._offset + self._gain * np.sin(self._rate * t + self._shift)
        n = self._n
        return JointReference(t=t, q=r[:n], v=r[n : 2 * n], a=r[2 * n :])

    def coefficients(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``(offset, gain, rate, shift)``, each (3n,), with ``[q; v; a] = offset + gain ·
        sin(rate · t + shift)``: what :meth:`sample` evaluates, for a batch of sinusoids to
        stack (copies). Offset and gain in [rad], [rad/s], [rad/s²] by block of n, rate in
        [rad/s], shift in [rad]."""
        return self._offset.copy(), self._gain.copy(), self._rate.copy(), self._shift.copy()

    def extremes(self, order: int) -> Extremes:
        """Per-joint lowest and highest value over all time of q (``order`` 0) [rad], q̇ (1)
        [rad/s] or q̈ (2) [rad/s²], with the first time [s] ≥ 0 each is reached."""
        n = self._n
        gain = self._gain[order * n : (order + 1) * n]
        shift = self._shift[order * n : (order + 1) * n]
        centre = self.q0 if order == 0 else np.zeros(n)
        moving = self._omega > 0
        rate = np.where(moving, self._omega, 1.0)
        # sin(ω t + ψ) = ±1 at ω t + ψ = ±π/2; take the first such t ≥ 0.
        t_plus = np.mod(0.5 * math.pi - shift, 2.0 * math.pi) / rate
        t_minus = np.mod(-0.5 * math.pi - shift, 2.0 * math.pi) / rate
        positive = gain >= 0
        high = np.where(moving, centre + np.abs(gain), centre + gain * np.sin(shift))
        low = np.where(moving, centre - np.abs(gain), high)
        t_high = np.where(moving, np.where(positive, t_plus, t_minus), 0.0)
        t_low = np.where(moving, np.where(positive, t_minus, t_plus), 0.0)
        return Extremes(low, t_low, high, t_high)
