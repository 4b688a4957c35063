"""The engine under every polynomial trajectory: per-joint piecewise polynomials in time.

Cubic, quintic, minimum-jerk, trapezoidal (LSPB) and spline trajectories all reduce to this: on
segment ``k`` (``breaks[k] ≤ t ≤ breaks[k+1]``) joint ``j`` follows
``q_j(t) = Σ_i c[k, j, i] u^i`` with local time ``u = t − breaks[k]``.
"""

from __future__ import annotations

from bisect import bisect_right

import numpy as np

from roboctl.capability import Capability
from roboctl.models.limits import JointLimits
from roboctl.trajectories._limit_check import Extremes, check_dof, check_extremes
from roboctl.types import FloatArray, JointReference


class PiecewisePolynomial:
    """Joint positions [rad] piecewise polynomial in time, with velocities and accelerations.

    Before ``breaks[0]`` it holds ``q_before`` at rest, after ``breaks[-1]`` it holds
    ``q_after`` at rest; at the break times themselves it returns the polynomial's values (so a
    boundary velocity given to a segment is exactly what ``sample`` returns there).

    Args:
        breaks: Segment boundaries [s], shape (K+1,), strictly increasing.
        coefficients: Ascending power coefficients in local time [rad/s^i], shape
            (K, n, d+1).
        q_before: Positions [rad] held before the start; default: the value at ``breaks[0]``.
        q_after: Positions [rad] held after the end; default: the value at ``breaks[-1]``.
    """

    #: What the trajectory gives a controller: a joint reference every tick.
    provides: Capability = Capability.JOINT_REFERENCE

    def __init__(
        self,
        breaks: FloatArray,
        coefficients: FloatArray,
        q_before: FloatArray | None = None,
        q_after: FloatArray | None = None,
    ) -> None:
        self.breaks = np.array(breaks, dtype=float)
        self.coefficients = np.array(coefficients, dtype=float)
        segments, n, terms = self.coefficients.shape
        if self.breaks.shape != (segments + 1,) or not (np.diff(self.breaks) > 0).all():
            raise ValueError("breaks must be strictly increasing, one more than the segments")
        self._n = int(n)
        self._degree = int(terms) - 1
        velocity = self.derivative(1)
        acceleration = self.derivative(2)
        # One (3n × d+1) matrix per segment: a single matrix–vector product with the powers of
        # u gives q, v and a together. Per-joint Horner on 7-vectors would cost ~15 NumPy
        # calls of ~0.5 µs each; this costs one.
        self._matrices = [
            np.ascontiguousarray(np.vstack((self.coefficients[k], velocity[k], acceleration[k])))
            for k in range(segments)
        ]
        self._breaks_list: list[float] = self.breaks.tolist()
        self._t_start = float(self._breaks_list[0])
        self._t_end = float(self._breaks_list[-1])
        self._last = int(segments) - 1
        # The held arrays are shared by every sample outside the motion: read-only, so a
        # caller that writes into a reference gets an error instead of moving the pose.
        zeros = _read_only(np.zeros(n))
        first = _read_only(self.sample(self._t_start).q if q_before is None else q_before)
        last = _read_only(self.sample(self._t_end).q if q_after is None else q_after)
        self._before = (first, zeros)
        self._after = (last, zeros)

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self._n

    @property
    def t_start(self) -> float:
        """Start time [s]."""
        return self._t_start

    @property
    def t_end(self) -> float:
        """End time [s]."""
        return self._t_end

    @property
    def duration(self) -> float:
        """Time [s] after which the reference stays constant (the end time)."""
        return self._t_end

    def check_limits(self, limits: JointLimits, remedy: str) -> None:
        """Raise TrajectoryLimitViolation if any sample would break ``limits``.

        Exact: the extremes come from the roots of the derivative polynomials.

        Args:
            limits: The robot's joint limits.
            remedy: How to fix a broken velocity or acceleration limit, for the message.
        """
        check_dof(limits, self._n)
        check_extremes(limits, self.extremes(0), self.extremes(1), self.extremes(2), remedy)

    def derivative(self, order: int) -> FloatArray:
        """Coefficients of the ``order``-th time derivative, same shape as ``coefficients``."""
        result = self.coefficients.copy()
        for _ in range(order):
            powers = np.arange(1, result.shape[2], dtype=float)
            shifted = np.zeros_like(result)
            shifted[:, :, :-1] = result[:, :, 1:] * powers
            result = shifted
        return result

    def sample(self, t: float) -> JointReference:
        """Reference at time ``t`` [s]; rest outside ``[t_start, t_end]``."""
        if t < self._t_start:
            q, zeros = self._before
            return JointReference(t=t, q=q, v=zeros, a=zeros)
        if t > self._t_end:
            q, zeros = self._after
            return JointReference(t=t, q=q, v=zeros, a=zeros)
        k = bisect_right(self._breaks_list, t) - 1
        if k > self._last:
            k = self._last  # t == t_end belongs to the last segment
        u = t - self._breaks_list[k]
        powers = [1.0]
        for _ in range(self._degree):
            powers.append(powers[-1] * u)
        r = self._matrices[k] @ np.array(powers)
        # Read-only like the held arrays: every sample then has one array type, so a compiled
        # law meets no new argument type (and compiles nothing) when the motion ends mid-run.
        r.flags.writeable = False
        n = self._n
        return JointReference(t=t, q=r[:n], v=r[n : 2 * n], a=r[2 * n :])

    def extremes(self, order: int) -> Extremes:
        """Exact per-joint extremes of the ``order``-th derivative (0: q, 1: v, 2: a).

        On each segment a polynomial's extremes lie at the segment ends or where its
        derivative vanishes; those roots come from ``np.roots``. Real parts of complex roots
        are kept too (clipped into the segment): evaluating at an extra point can never
        overstate an extreme, and it keeps near-double roots that rounding made complex.
        """
        p = self.derivative(order)
        dp = self.derivative(order + 1)
        segments, n, terms = p.shape
        durations = np.diff(self.breaks)
        # Candidates per (segment, joint): both ends plus up to d−1 roots; pad with u = 0.
        candidates = np.zeros((segments, n, terms + 1))
        candidates[:, :, 1] = durations[:, None]
        for k in range(segments):
            for j in range(n):
                roots = np.roots(dp[k, j, ::-1])
                if roots.size:
                    inside = np.clip(roots.real, 0.0, durations[k])
                    candidates[k, j, 2 : 2 + inside.size] = inside
        powers = candidates[..., None] ** np.arange(terms)
        values = np.einsum("kjci,kji->kjc", powers, p)
        times = self.breaks[:-1, None, None] + candidates
        # Flatten segments and candidates per joint, then pick each joint's extreme.
        values = values.transpose(1, 0, 2).reshape(n, -1)
        times = times.transpose(1, 0, 2).reshape(n, -1)
        low, t_low = _earliest_extreme(-values, times)
        high, t_high = _earliest_extreme(values, times)
        return Extremes(-low, t_low, high, t_high)


def _earliest_extreme(values: FloatArray, times: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Per row, the largest value and the earliest time it is reached (up to rounding), so a
    flat maximum (a cruise phase) is reported where it begins."""
    peak = values.max(axis=1)
    ties = values >= (peak - 1e-12 * np.maximum(np.abs(peak), 1.0))[:, None]
    first = np.where(ties, times, np.inf).argmin(axis=1)
    rows = np.arange(values.shape[0])
    return peak, times[rows, first]


def _read_only(array: FloatArray) -> FloatArray:
    copy = np.array(array, dtype=float)
    copy.setflags(write=False)
    return copy
