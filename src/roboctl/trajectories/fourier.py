"""Finite Fourier-series excitation trajectories for identification (Swevers et al., 1997)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from roboctl._validation import ArrayLike
from roboctl.capability import Capability
from roboctl.errors import NonFiniteValue
from roboctl.models.limits import JointLimits
from roboctl.trajectories._arguments import joint_vector
from roboctl.trajectories._limit_check import Extremes, check_dof, check_extremes
from roboctl.types import FloatArray, JointReference

IndexArray = NDArray[np.intp]

#: Grid points per period of the highest harmonic used to bracket the extremes before they are
#: polished by Newton's method; 32 brackets every extremum of a sum of N harmonics.
_GRID_PER_HARMONIC_PERIOD = 32
#: Newton iterations on q̇ = 0 (resp. q̈, q⃛) from each bracketing grid point; convergence is
#: quadratic from within half a grid step, so 6 reach rounding.
_NEWTON_ITERATIONS = 6


class FourierTrajectory:
    """The periodic excitation of Swevers, Ganseman, Tükel, De Schutter and Van Brussel (IEEE
    Trans. Robot. Autom. 13(5), 1997), for each joint ``i``:

    ``q_i(t) = q0_i + Σ_{l=1..N} [ a_il/(ω_f l) sin(ω_f l t) − b_il/(ω_f l) cos(ω_f l t) ]``

    so ``q̇_i = Σ a_il cos(ω_f l t) + b_il sin(ω_f l t)``: ``a`` and ``b`` are velocity
    amplitudes [rad/s]. ``ω_f = 2π base_frequency`` and the period is ``1 / base_frequency``.
    With ``2N ≥`` the number of parameters per joint to identify, the excitation is
    persistently exciting; being periodic, it lets measurements be averaged over periods.

    Defined for every ``t`` (negative times included), so :attr:`duration` is ``inf``; note
    that ``q(0) = q0 − Σ b_il/(ω_f l)`` is not ``q0`` in general. Start the robot at
    ``sample(0.0)``; :meth:`random_within_limits` can make that sample a state of rest.

    Args:
        q0: Offsets [rad], shape (n,).
        sine_coefficients: ``a_il`` [rad/s], shape (n, N).
        cosine_coefficients: ``b_il`` [rad/s], shape (n, N).
        base_frequency: ``ω_f / 2π`` [Hz], positive.
        limits: Joint limits to enforce; ``None`` leaves the motion unchecked.

    Raises:
        TrajectoryLimitViolation: If the motion breaks a joint limit. The extremes of q, q̇
            and q̈ over one period are bracketed on a grid of 32 points per period of the
            highest harmonic (step ``1 / (32 N base_frequency)`` [s]) and then polished by
            Newton's method on the next derivative, so they are exact to rounding.
    """

    #: What the trajectory gives a controller: a joint reference every tick.
    provides: Capability = Capability.JOINT_REFERENCE

    def __init__(
        self,
        q0: ArrayLike,
        sine_coefficients: ArrayLike,
        cosine_coefficients: ArrayLike,
        base_frequency: float,
        *,
        limits: JointLimits | None = None,
    ) -> None:
        self.q0 = joint_vector("q0", q0)
        n = self.q0.size
        self.sine_coefficients = _coefficients("sine_coefficients", sine_coefficients, n, None)
        harmonics = self.sine_coefficients.shape[1]
        self.cosine_coefficients = _coefficients(
            "cosine_coefficients", cosine_coefficients, n, harmonics
        )
        if not (math.isfinite(base_frequency) and base_frequency > 0):
            raise ValueError(
                f"base_frequency must be a positive frequency [Hz], got {base_frequency}"
            )
        self.base_frequency = float(base_frequency)
        self._n = n
        w = 2.0 * math.pi * self.base_frequency * np.arange(1, harmonics + 1)
        self._w = w
        a, b = self.sine_coefficients, self.cosine_coefficients
        # The basis is sin(W t + Φ) = [sin(w t); cos(w t); 1] (cos as a shifted sine, the
        # constant as sin(π/2) = 1 exactly), so one ufunc call and one matrix–vector product
        # give q, q̇ and q̈ together.
        self._rate = np.concatenate((w, w, [0.0]))
        quarter_turn = np.full(harmonics + 1, 0.5 * math.pi)
        self._shift = np.concatenate((np.zeros(harmonics), quarter_turn))
        zeros = np.zeros((n, 1))
        self._matrix = np.vstack(
            (
                np.hstack((a / w, -b / w, self.q0[:, None])),
                np.hstack((b, a, zeros)),
                np.hstack((-a * w, b * w, zeros)),
            )
        )
        if limits is not None:
            check_dof(limits, n)
            check_extremes(
                limits,
                self.extremes(0),
                self.extremes(1),
                self.extremes(2),
                "lower the coefficients or the base frequency",
            )

    @classmethod
    def random_within_limits(
        cls,
        limits: JointLimits,
        harmonics: int,
        base_frequency: float,
        seed: int | np.random.Generator,
        *,
        q0: ArrayLike | None = None,
        margin: float = 0.1,
        start_at_rest: bool = True,
    ) -> FourierTrajectory:
        """Random coefficients, scaled down until q, q̇ and q̈ stay inside ``limits`` with
        ``margin`` to spare.

        Coefficients are drawn standard normal, then all multiplied by the largest factor
        that keeps every joint within ``(1 − margin)`` of its velocity and acceleration
        limits and of its distance from ``q0`` to each position limit. Since q − q0, q̇ and
        q̈ are linear in the coefficients, the scaled extremes are the unscaled ones times
        that factor, exactly.

        Args:
            limits: The robot's joint limits; at least one must be finite for some joint.
            harmonics: Number of harmonics ``N`` ≥ 1 (≥ 2 with ``start_at_rest``).
            base_frequency: ``ω_f / 2π`` [Hz], positive.
            seed: Seed or generator for the coefficients (reproducible).
            q0: Offsets [rad], strictly inside the position limits; default: the middle of
                each joint's range (0 where the range is unbounded).
            margin: Share of each limit to leave unused, in [0, 1).
            start_at_rest: Project the coefficients so that ``q̇(0) = q̈(0) = 0``
                (``Σ_l a_il = 0`` and ``Σ_l l b_il = 0``), so a robot at rest at
                ``sample(0.0).q`` can follow from the first tick.
        """
        n = limits.dof
        if not (isinstance(harmonics, int) and harmonics >= (2 if start_at_rest else 1)):
            raise ValueError(
                f"harmonics must be an integer ≥ {2 if start_at_rest else 1}, got {harmonics!r}"
                + (" (starting at rest takes two constraints per joint)" if start_at_rest else "")
            )
        if not 0.0 <= margin < 1.0:
            raise ValueError(f"margin must be in [0, 1), got {margin}")
        low, high = limits.position_min, limits.position_max
        if q0 is None:
            bounded = np.isfinite(low) & np.isfinite(high)
            middle = 0.5 * (np.where(bounded, low, 0.0) + np.where(bounded, high, 0.0))
            offset = np.where(bounded, middle, np.minimum(np.maximum(0.0, low), high))
        else:
            offset = joint_vector("q0", q0)
            check_dof(limits, offset.size)
        if not ((offset > low) & (offset < high)).all():
            raise ValueError(
                f"q0 {offset.tolist()} must lie strictly inside the position limits "
                f"[{low.tolist()}, {high.tolist()}]"
            )
        rng = np.random.default_rng(seed)
        a = rng.standard_normal((n, harmonics))
        b = rng.standard_normal((n, harmonics))
        if start_at_rest:
            order = np.arange(1, harmonics + 1, dtype=float)
            a -= a.mean(axis=1, keepdims=True)
            b -= np.outer(b @ order / (order @ order), order)
        unit = cls(offset, a, b, base_frequency)
        position, velocity, acceleration = unit.extremes(0), unit.extremes(1), unit.extremes(2)
        room = 1.0 - margin
        ratios = np.concatenate(
            (
                _ratio(room * (high - offset), position.high - offset),
                _ratio(room * (offset - low), offset - position.low),
                _ratio(room * limits.velocity_max, np.maximum(velocity.high, -velocity.low)),
                _ratio(
                    room * limits.acceleration_max,
                    np.maximum(acceleration.high, -acceleration.low),
                ),
            )
        )
        scale = float(ratios.min())
        if not math.isfinite(scale):
            raise ValueError(
                "every position, velocity and acceleration limit is infinite, so nothing sets "
                "the amplitude; pass finite limits (e.g. a velocity limit)"
            )
        return cls(offset, scale * a, scale * b, base_frequency, limits=limits)

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self._n

    @property
    def harmonics(self) -> int:
        """Number of harmonics ``N``."""
        return int(self._w.size)

    @property
    def period(self) -> float:
        """Period ``2π / ω_f`` [s]."""
        return 1.0 / self.base_frequency

    @property
    def duration(self) -> float:
        """``inf``: the reference is periodic and never settles."""
        return math.inf

    def sample(self, t: float) -> JointReference:
        """Reference at time ``t`` [s]."""
        r = self._matrix @ np.sin(self._rate * t + self._shift)
        n = self._n
        return JointReference(t=t, q=r[:n], v=r[n : 2 * n], a=r[2 * n :])

    def extremes(self, order: int) -> Extremes:
        """Per-joint lowest and highest value over one period of q (``order`` 0) [rad],
        q̇ (1) [rad/s] or q̈ (2) [rad/s²], with the times [s] in ``[0, period)``.

        Grid bracketing then Newton polishing (see the class docstring).
        """
        grid = _GRID_PER_HARMONIC_PERIOD * self.harmonics
        times: FloatArray = np.arange(grid, dtype=float) * (self.period / grid)
        values = self._derivative(order, times[None, :], np.arange(self._n)[:, None])
        high, t_high = self._polished(order, values, times, +1.0)
        low, t_low = self._polished(order, values, times, -1.0)
        return Extremes(low, t_low, high, t_high)

    def _derivative(self, order: int, t: FloatArray, joint: IndexArray) -> FloatArray:
        """The ``order``-th derivative of q for joints ``joint`` at times ``t`` (broadcast)."""
        # d/dt of (S sin + C cos) is (−w C) sin + (w S) cos; start from q's S = a/w, C = −b/w.
        S, C = self.sine_coefficients / self._w, -self.cosine_coefficients / self._w
        for _ in range(order):
            S, C = -self._w * C, self._w * S
        angles = np.multiply.outer(t, self._w)
        sines = (np.sin(angles) * S[joint]).sum(-1)
        result: FloatArray = sines + (np.cos(angles) * C[joint]).sum(-1)
        return result + self.q0[joint] if order == 0 else result

    def _polished(
        self, order: int, values: FloatArray, times: FloatArray, direction: float
    ) -> tuple[FloatArray, FloatArray]:
        """Per-joint max (``direction`` +1) or min (−1) of ``values`` (n × grid), refined."""
        signed = direction * values
        previous, following = np.roll(signed, 1, axis=1), np.roll(signed, -1, axis=1)
        joints, indices = np.nonzero((signed >= previous) & (signed >= following))
        step = times[1] - times[0]
        t = times[indices]
        for _ in range(_NEWTON_ITERATIONS):
            slope = direction * self._derivative(order + 1, t, joints)
            curvature = direction * self._derivative(order + 2, t, joints)
            # Only steps towards a maximum of the signed function that stay in the bracket.
            safe = np.where(curvature < 0, curvature, -1.0)
            move = np.where(curvature < 0, -slope / safe, 0.0)
            move = np.where(np.abs(move) <= step, move, 0.0)
            t = t + move
        refined = direction * self._derivative(order, t, joints)
        grid_values = signed[joints, indices]
        better = refined > grid_values
        candidate = np.where(better, refined, grid_values)
        candidate_t = np.where(better, t, times[indices])
        best = np.empty(self._n)
        best_t = np.empty(self._n)
        for j in range(self._n):  # every joint has a candidate: its grid maximum
            mine = np.flatnonzero(joints == j)
            k = mine[np.argmax(candidate[mine])]
            best[j], best_t[j] = candidate[k], candidate_t[k]
        return direction * best, np.mod(best_t, self.period)


def _coefficients(name: str, value: ArrayLike, n: int, harmonics: int | None) -> FloatArray:
    array = np.array(value, dtype=float)
    if array.ndim != 2 or array.shape[0] != n or array.shape[1] == 0:
        raise ValueError(
            f"{name} must have shape ({n}, N): one row of N ≥ 1 harmonics per joint, "
            f"got shape {array.shape}"
        )
    if harmonics is not None and array.shape[1] != harmonics:
        raise ValueError(
            f"{name} has {array.shape[1]} harmonics but sine_coefficients has {harmonics}; "
            "pass the same number of sine and cosine coefficients"
        )
    if not np.isfinite(array).all():
        raise NonFiniteValue(name, array.ravel())
    return array


def _ratio(room: FloatArray, used: FloatArray) -> FloatArray:
    """room / used where used > 0 and room is finite; inf where nothing binds."""
    binding = (used > 0) & np.isfinite(room)
    return np.where(binding, room / np.where(binding, used, 1.0), np.inf)
