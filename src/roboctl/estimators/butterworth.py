"""A causal Butterworth low-pass run sample by sample on several channels at once."""

from __future__ import annotations

import numpy as np

from roboctl.types import FloatArray


class ButterworthFilter:
    """Digital Butterworth low-pass (designed by scipy), one sample at a time.

    Second-order sections in transposed direct form II, vectorised over channels: the same
    arithmetic as ``scipy.signal.sosfilt``, without its per-call overhead.

    Args:
        cutoff_hz: −3 dB frequency [Hz], below Nyquist.
        sample_rate_hz: Sampling rate [Hz].
        channels: Number of independent signals filtered together (e.g. joints).
        order: Filter order (≥ 1).
    """

    def __init__(
        self, cutoff_hz: float, sample_rate_hz: float, channels: int, order: int = 2
    ) -> None:
        if not (np.isfinite(sample_rate_hz) and sample_rate_hz > 0):
            raise ValueError(f"sample_rate_hz must be positive, got {sample_rate_hz}")
        nyquist = 0.5 * sample_rate_hz
        if not (np.isfinite(cutoff_hz) and 0 < cutoff_hz < nyquist):
            raise ValueError(
                f"cutoff_hz must lie in (0, {nyquist:g}) Hz (the Nyquist frequency), "
                f"got {cutoff_hz}"
            )
        if order < 1 or channels < 1:
            raise ValueError(f"order and channels must be ≥ 1, got {order} and {channels}")
        self.cutoff_hz = float(cutoff_hz)
        self.sample_rate_hz = float(sample_rate_hz)
        self.order = int(order)
        import scipy.signal  # deferred: scipy.signal takes ~1 s to import

        self.sos: FloatArray = scipy.signal.butter(
            order, cutoff_hz, btype="low", fs=sample_rate_hz, output="sos"
        )
        self._sections = [
            (b0, b1, b2, a1, a2) for b0, b1, b2, _, a1, a2 in self.sos.astype(float).tolist()
        ]
        # Per-section DC gain of the state recursion, to start at rest on the first sample.
        self._zi: FloatArray = scipy.signal.sosfilt_zi(self.sos)
        self._z = np.zeros((len(self._sections), 2, channels))
        self.channels = channels

    def reset(self, x0: FloatArray) -> FloatArray:
        """Start as if ``x0`` had been the input forever (no start-up transient)."""
        self._z = self._zi[:, :, None] * np.asarray(x0, dtype=float)[None, None, :]
        return np.array(x0, dtype=float)

    def update(self, x: FloatArray) -> FloatArray:
        """Filter one sample per channel and return the output."""
        y = x
        z = self._z
        for i, (b0, b1, b2, a1, a2) in enumerate(self._sections):
            zi = z[i]
            out = b0 * y + zi[0]
            zi[0] = b1 * y - a1 * out + zi[1]
            zi[1] = b2 * y - a2 * out
            y = out
        return y
