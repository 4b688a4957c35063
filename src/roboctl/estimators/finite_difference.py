"""Joint velocity from encoder positions by backward differences, optionally low-passed."""

from __future__ import annotations

import numpy as np

from roboctl._validation import positive_period
from roboctl.capability import Capability
from roboctl.estimators.butterworth import ButterworthFilter
from roboctl.types import FloatArray, RobotState, SensorReading


class FiniteDifferenceEstimator:
    """``q̇ ≈ (q_k − q_(k−1)) / Δt`` from the encoder positions alone.

    With an encoder quantum Δ, each difference is wrong by up to Δ/Δt, so at 1 kHz a
    2^16-count encoder (Δ ≈ 96 µrad) gives ±0.1 rad/s of noise: the baseline the filters beat.
    The F/T reading, if any, passes through unchanged.

    Args:
        control_period: Time between readings Δt [s].
    """

    provides: Capability = Capability.NONE

    def __init__(self, control_period: float) -> None:
        self.control_period = positive_period(control_period)
        self._q_previous: FloatArray | None = None

    def reset(self, reading: SensorReading) -> RobotState:
        """Start from a reading, assuming the robot at rest."""
        self._q_previous = reading.q.copy()
        return RobotState(
            t=reading.t, q=reading.q, v=np.zeros_like(reading.q), wrench=reading.wrench
        )

    def update(self, reading: SensorReading) -> RobotState:
        """Difference the new encoder reading against the previous one."""
        if self._q_previous is None:
            return self.reset(reading)
        v = (reading.q - self._q_previous) / self.control_period
        self._q_previous = reading.q
        return RobotState(t=reading.t, q=reading.q, v=v, wrench=reading.wrench)


class FilteredDifferenceEstimator:
    """Backward differences followed by a causal Butterworth low-pass, sample by sample.

    The low-pass trades noise for lag: a second-order filter at cutoff ``f_c`` delays slow
    signals by about ``√2 / (2π f_c)`` seconds. The F/T reading, if any, passes through
    unchanged (unfiltered).

    Args:
        control_period: Time between readings [s].
        cutoff_hz: Filter cutoff [Hz].
        order: Filter order.
    """

    provides: Capability = Capability.NONE

    def __init__(self, control_period: float, cutoff_hz: float = 20.0, order: int = 2) -> None:
        self._difference = FiniteDifferenceEstimator(control_period)
        self._cutoff_hz = cutoff_hz
        self._order = order
        self._filter: ButterworthFilter | None = None

    def reset(self, reading: SensorReading) -> RobotState:
        """Start from a reading, at rest."""
        state = self._difference.reset(reading)
        self._filter = ButterworthFilter(
            self._cutoff_hz, 1.0 / self._difference.control_period, reading.q.size, self._order
        )
        self._filter.reset(state.v)
        return state

    def update(self, reading: SensorReading) -> RobotState:
        """Difference, then low-pass."""
        if self._filter is None:
            return self.reset(reading)
        raw = self._difference.update(reading)
        return RobotState(
            t=reading.t, q=reading.q, v=self._filter.update(raw.v), wrench=reading.wrench
        )
