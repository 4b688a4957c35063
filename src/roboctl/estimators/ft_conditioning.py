"""Force/torque sensor conditioning: bias removal, tool-gravity compensation, low-pass."""

from __future__ import annotations

import numpy as np

from roboctl._validation import ArrayLike, as_vector
from roboctl.estimators.butterworth import ButterworthFilter
from roboctl.types import FloatArray


class ForceTorqueConditioner:
    """Turns raw F/T readings into the contact wrench.

    A wrist sensor measures, in its own frame, the contact wrench plus the weight of
    everything mounted beyond it (the tool) plus an offset (bias) that drifts with
    temperature. Given the sensor's orientation, this removes the tool's weight, subtracts the
    bias recorded by :meth:`tare`, and low-passes the result.

    Readings are wrenches [N, N·m] in the sensor frame, linear part first, the torque taken
    about the sensor origin.

    Args:
        tool_mass: Mass beyond the sensor [kg].
        tool_com: Its centre of mass in the sensor frame [m].
        gravity: Gravity in the world frame [m/s²].
        cutoff_hz: Low-pass cutoff [Hz]; ``None`` for no filtering.
        sample_rate_hz: Reading rate [Hz] (needed with a cutoff).
    """

    def __init__(
        self,
        *,
        tool_mass: float = 0.0,
        tool_com: ArrayLike = (0.0, 0.0, 0.0),
        gravity: ArrayLike = (0.0, 0.0, -9.81),
        cutoff_hz: float | None = None,
        sample_rate_hz: float = 1000.0,
    ) -> None:
        if not (np.isfinite(tool_mass) and tool_mass >= 0):
            raise ValueError(f"tool_mass must be non-negative [kg], got {tool_mass}")
        self.tool_mass = float(tool_mass)
        self.tool_com = as_vector("tool_com", tool_com, 3)
        self._com = tuple(self.tool_com.tolist())
        self.gravity = as_vector("gravity", gravity, 3)
        self.bias = np.zeros(6)
        self._filter = (
            None if cutoff_hz is None else ButterworthFilter(cutoff_hz, sample_rate_hz, 6)
        )
        self._filter_started = False

    def tool_gravity_wrench(self, rotation_sensor_to_world: FloatArray) -> FloatArray:
        """The wrench the tool's weight puts on the sensor [N, N·m], sensor frame."""
        fx, fy, fz = (self.tool_mass * rotation_sensor_to_world.T @ self.gravity).tolist()
        cx, cy, cz = self._com
        # The cross product written out: np.cross costs more than the rest of the update.
        return np.array([fx, fy, fz, cy * fz - cz * fy, cz * fx - cx * fz, cx * fy - cy * fx])

    def tare(self, raw: ArrayLike, rotation_sensor_to_world: FloatArray) -> None:
        """Record the bias from a reading taken with no contact (e.g. averaged at rest)."""
        raw = as_vector("raw", raw, 6)
        self.bias = raw - self.tool_gravity_wrench(rotation_sensor_to_world)
        self._filter_started = False

    def condition(self, raw: FloatArray, rotation_sensor_to_world: FloatArray) -> FloatArray:
        """Contact wrench [N, N·m] in the sensor frame from one raw reading."""
        wrench = raw - self.bias - self.tool_gravity_wrench(rotation_sensor_to_world)
        if self._filter is None:
            return wrench
        if not self._filter_started:
            self._filter_started = True
            return self._filter.reset(wrench)
        return self._filter.update(wrench)
