"""The safety layer for N robots while it only limits: its checks, batched, say which worlds it
would act in; its limiter (saturation and rate limit) is applied to every world."""

from __future__ import annotations

import numpy as np

from roboctl.runtime.safety import SafetyController
from roboctl.types import FloatArray


class BatchedSafetyLimiter:
    """What :class:`~roboctl.runtime.safety.SafetyController` does to N robots while armed and
    inside every bound: nothing but saturate to ``±torque_max`` and rate-limit to
    ``torque_rate_max · control_period`` per tick, starting from the saturated ``g(q0)``.

    Everything else the layer does — a joint in the soft band of its position limits (the
    virtual wall), a speed at its limit, a non-finite state, reference or command, a frozen
    clock, a trip and the safe hold — is not reproduced: :meth:`acts` flags the worlds where
    the single layer would do any of it, and the caller runs those worlds robot by robot.
    Only an untimed layer (``compute_deadline`` infinite, as in simulated time) is batched:
    a timed one trips on the wall clock.

    Args:
        guard: The single layer whose limits and model every world uses.
        num_worlds: ``N``.

    Raises:
        ValueError: For a layer with a compute deadline, or with no worlds.
    """

    def __init__(self, guard: SafetyController, num_worlds: int) -> None:
        limits = guard.limits
        if np.isfinite(limits.compute_deadline):
            raise ValueError(
                "a safety layer with a compute deadline trips on the wall clock, which a batch "
                "shares between worlds; batch only untimed layers (compute_deadline = inf)"
            )
        if num_worlds < 1:
            raise ValueError(f"num_worlds must be a positive count, got {num_worlds}")
        self.model = guard.model
        self._tau_max = limits.torque_max
        self._neg_tau_max = -limits.torque_max
        self._delta_max = limits.torque_rate_max * guard.control_period
        self._rate_limited = bool(np.isfinite(self._delta_max).any())
        margin = limits.position_margin
        self._soft_lo = limits.position_min + margin
        self._soft_hi = limits.position_max - margin
        self._v_max = limits.velocity_max
        self._neg_v_max = -limits.velocity_max
        self._last_tau = np.zeros((num_worlds, guard.dof))
        self._last_t = np.full(num_worlds, -np.inf)

    def reset(self, q: FloatArray) -> None:
        """Start every world's rate limiter from its saturated ``g(q)`` [N·m] (``q`` [rad],
        (N, n), the state the layer is reset with), as the single layer's ``reset`` does."""
        for i, qi in enumerate(q):
            g = self.model.gravity(qi)
            self._last_tau[i] = np.minimum(np.maximum(g, self._neg_tau_max), self._tau_max)
        self._last_t[:] = -np.inf

    def acts(self, t: FloatArray, q: FloatArray, v: FloatArray) -> np.ndarray:
        """Worlds, (N,) bool, where the single layer would do more than limit at this state
        (time ``t`` [s] (N,), ``q`` [rad] and ``v`` [rad/s] (N, n)): a reading no newer than
        the last, a non-finite value, a joint in the soft band or beyond, a speed at its limit.
        """
        inside = (self._soft_lo < q) & (q < self._soft_hi) & (self._neg_v_max < v)
        inside &= v < self._v_max  # NaN compares False: a non-finite state acts too
        acting: np.ndarray = ~inside.all(axis=1) | ~(t > self._last_t)
        self._last_t = np.where(acting, self._last_t, t)
        return acting

    def limit(self, tau: FloatArray) -> FloatArray:
        """Saturate and rate-limit ``tau`` [N·m] (N, n) row by row (each row exactly what the
        single layer's limiter gives); a fresh array."""
        if self._rate_limited:
            last, delta = self._last_tau, self._delta_max
            lower = last - delta
            np.maximum(lower, self._neg_tau_max, out=lower)
            upper = last + delta
            np.minimum(upper, self._tau_max, out=upper)
        else:
            lower, upper = self._neg_tau_max, self._tau_max
        out = np.maximum(tau, lower)
        np.minimum(out, upper, out=out)
        self._last_tau = out
        return out.copy()
