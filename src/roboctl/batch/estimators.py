"""Joint-velocity estimators for N robots: one filter state per world, updated together."""

from __future__ import annotations

import numpy as np

from roboctl.errors import DimensionMismatch
from roboctl.estimators.kalman import KalmanVelocityEstimator
from roboctl.types import FloatArray


class BatchedKalmanVelocity:
    """:class:`~roboctl.estimators.kalman.KalmanVelocityEstimator` for N robots: the same
    steady-state gain and transition, one filter state per world.

    Each world's prediction ``F x`` is the single filter's own product on a ``(order, n)``
    block (a stacked product would sum in another order and differ by ulps); the correction
    is elementwise and vectorised over worlds. So every world's estimate equals its single
    filter's bit for bit.

    Args:
        estimator: The single filter (its gain and transition are shared by every world).
        num_worlds: ``N``.
        dof: Joints per world.
    """

    def __init__(self, estimator: KalmanVelocityEstimator, num_worlds: int, dof: int) -> None:
        if num_worlds < 1 or dof < 1:
            raise ValueError(
                f"num_worlds and dof must be positive counts, got {num_worlds} and {dof}"
            )
        self.transition: FloatArray = estimator.transition
        self._gain = estimator.gain[None, :, None]  # (1, order, 1): broadcast over worlds, joints
        self._x = np.zeros((num_worlds, estimator.transition.shape[0], dof))

    def reset(self, q: FloatArray) -> FloatArray:
        """Start every world at its measured positions ``q`` [rad] (N, n), at rest; returns the
        velocity estimates [rad/s] (zeros)."""
        if q.shape != (self._x.shape[0], self._x.shape[2]):
            raise DimensionMismatch("q", (self._x.shape[0], self._x.shape[2]), q.shape)
        self._x[:] = 0.0
        self._x[:, 0] = q
        return np.zeros_like(q)

    def update(self, q: FloatArray) -> FloatArray:
        """Predict one period ahead, correct with the new encoder positions ``q`` [rad] (N, n);
        returns the velocity estimates [rad/s] (N, n), a fresh array."""
        x, transition = self._x, self.transition
        for i in range(x.shape[0]):
            x[i] = transition @ x[i]
        x += self._gain * (q - x[:, 0])[:, None, :]
        return x[:, 1].copy()
