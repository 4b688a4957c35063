"""Timing statistics of a multi-rate run, per layer and per base tick, like ros2_control's.

For each layer (and for the base tick as a whole) a run reports:

* **compute time** — wall time of the layer's ``update`` (for the whole tick: from wake-up to
  the end of the plant step, logging included), p50/p99/max [µs];
* **period error** — ``|actual period − nominal period|`` between consecutive executions,
  p50/p99/max [µs]; exactly 0 in simulated time, where tick times are ``k / rate`` by
  construction. A skipped cycle shows up here as a period error of a whole period or more;
* **deadline misses** — scheduled cycles that never ran, because an overrun made the
  executor skip them (it skips rather than catches up);
* **overruns** — executions that ended after their deadline (the layer's next release in
  real time; one nominal period after the start in simulated time, i.e. "would not keep up").
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

#: Keys every timing dictionary carries (what ``roboctl rt`` prints).
TIMING_KEYS = (
    "ticks",
    "deadline_misses",
    "overruns",
    "period_error_us_p50",
    "period_error_us_p99",
    "period_error_us_max",
    "compute_us_p50",
    "compute_us_p99",
    "compute_us_max",
)


class LayerTiming(NamedTuple):
    """Timing of one layer (or of the base tick, named ``"tick"``) over a run.

    Attributes:
        name: Layer name (``planning``, ``motion``, ``force``, ``servo``) or ``tick``.
        rate_hz: Nominal rate [Hz].
        ticks: Executions that ran.
        deadline_misses: Scheduled cycles skipped after an overrun (never run).
        overruns: Executions that ended after their deadline.
        period_error_us_p50: Median ``|period − nominal|`` [µs]; NaN with fewer than two runs.
        period_error_us_p99: 99th percentile of the period error [µs].
        period_error_us_max: Largest period error [µs].
        compute_us_p50: Median compute time [µs].
        compute_us_p99: 99th percentile of the compute time [µs].
        compute_us_max: Longest compute time [µs].
    """

    name: str
    rate_hz: float
    ticks: int
    deadline_misses: int
    overruns: int
    period_error_us_p50: float
    period_error_us_p99: float
    period_error_us_max: float
    compute_us_p50: float
    compute_us_p99: float
    compute_us_max: float

    def to_dict(self) -> dict[str, float | int | str | None]:
        """The fields as a JSON-ready dictionary (NaN becomes ``None``)."""
        return {key: _json_number(value) for key, value in self._asdict().items()}


class TimingStatistics(NamedTuple):
    """Timing of a whole run: the base tick and every layer.

    Attributes:
        real_time: Whether the run was paced by the wall clock (else simulated time).
        pacing: The pacing strategy's name in real time, ``None`` in simulated time.
        base_rate_hz: Rate of the base tick (the fastest layer) [Hz].
        duration_s: Time the run covered [s] (simulated time = scheduled wall time).
        wall_time_s: Wall time the run took [s].
        overall: The base tick as a whole (name ``"tick"``).
        layers: Each layer, in execution order (slowest first).
    """

    real_time: bool
    pacing: str | None
    base_rate_hz: float
    duration_s: float
    wall_time_s: float
    overall: LayerTiming
    layers: tuple[LayerTiming, ...]

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready dictionary: the overall figures at the top level (keys in
        :data:`TIMING_KEYS`), plus ``layers`` mapping each layer's name to its figures."""
        result: dict[str, object] = {
            "real_time": self.real_time,
            "pacing": self.pacing,
            "base_rate_hz": self.base_rate_hz,
            "duration_s": self.duration_s,
            "wall_time_s": self.wall_time_s,
        }
        overall = self.overall.to_dict()
        result.update({key: overall[key] for key in TIMING_KEYS})
        result["layers"] = {layer.name: layer.to_dict() for layer in self.layers}
        return result

    def layer(self, name: str) -> LayerTiming:
        """The timing of the layer called ``name``.

        Raises:
            KeyError: If no layer has that name (the names are listed).
        """
        for layer in self.layers:
            if layer.name == name:
                return layer
        raise KeyError(
            f"no layer {name!r} in this run; layers: {', '.join(x.name for x in self.layers)}"
        )


class TimingRecorder:
    """Collects start/end times of one layer's executions over a run (cheap to append to on
    the hot path; the statistics are computed once, at the end).

    Args:
        name: Layer name.
        rate_hz: Nominal rate [Hz].
        capacity: Most executions the run can have (a hint; the recorder grows past it).
    """

    def __init__(self, name: str, rate_hz: float, capacity: int) -> None:
        del capacity  # lists grow; kept for the call sites' intent
        self.name = name
        self.rate_hz = float(rate_hz)
        self.period_ns = 1e9 / self.rate_hz
        # One executions at a time (record) in lists; many at once (extend) as arrays, kept
        # as they come: no round trip through Python integers. Columns: start, end, deadline.
        self._start: list[int] = []
        self._end: list[int] = []
        self._deadline: list[int] = []
        self._blocks: list[NDArray[np.int64]] = []

    def record(self, start_ns: int, end_ns: int, deadline_ns: int) -> None:
        """One execution from ``start_ns`` to ``end_ns`` that was due by ``deadline_ns``."""
        self._start.append(start_ns)
        self._end.append(end_ns)
        self._deadline.append(deadline_ns)

    def extend(
        self,
        start_ns: NDArray[np.int64],
        end_ns: NDArray[np.int64],
        deadline_ns: NDArray[np.int64],
    ) -> None:
        """Many executions at once (the engine's lockstep loop records them in bulk)."""
        self._flush()
        self._blocks.append(np.stack([start_ns, end_ns, deadline_ns]).astype(np.int64))

    def _flush(self) -> None:
        if self._start:
            self._blocks.append(np.array([self._start, self._end, self._deadline], np.int64))
            self._start, self._end, self._deadline = [], [], []

    def _columns(self) -> NDArray[np.int64]:
        """(3, executions): start, end and deadline [ns], in the order recorded."""
        self._flush()
        if len(self._blocks) != 1:
            empty = [np.empty((3, 0), dtype=np.int64)]
            self._blocks = [np.concatenate(self._blocks or empty, axis=1)]
        return self._blocks[0]

    @property
    def count(self) -> int:
        """Executions recorded."""
        return len(self._start) + sum(int(block.shape[1]) for block in self._blocks)

    @property
    def compute_ns(self) -> NDArray[np.int64]:
        """Compute time of each recorded execution [ns]."""
        columns = self._columns()
        result: NDArray[np.int64] = columns[1] - columns[0]
        return result

    @property
    def start_ns(self) -> NDArray[np.int64]:
        """Start time of each recorded execution [ns] on the executor's clock."""
        start: NDArray[np.int64] = self._columns()[0].copy()
        return start

    def summary(self, *, scheduled: int, real_time: bool) -> LayerTiming:
        """Statistics over the recorded executions.

        Args:
            scheduled: Cycles the run scheduled for this layer; those not recorded were
                skipped (deadline misses).
            real_time: Whether periods come from the wall clock; in simulated time they are
                exact and the period error is 0.
        """
        n = self.count
        compute_us = self.compute_ns / 1e3
        if n >= 2 and real_time:
            period_error_us = np.abs(np.diff(self._columns()[0]) - self.period_ns) / 1e3
        elif n >= 2:
            period_error_us = np.zeros(n - 1)
        else:
            period_error_us = np.empty(0)
        columns = self._columns()
        overruns = int((columns[1] > columns[2]).sum())
        pe50, pe99, pemax = _percentiles(period_error_us)
        c50, c99, cmax = _percentiles(compute_us)
        return LayerTiming(
            name=self.name,
            rate_hz=self.rate_hz,
            ticks=n,
            deadline_misses=max(scheduled - n, 0),
            overruns=overruns,
            period_error_us_p50=pe50,
            period_error_us_p99=pe99,
            period_error_us_max=pemax,
            compute_us_p50=c50,
            compute_us_p99=c99,
            compute_us_max=cmax,
        )


def _percentiles(values: NDArray[np.float64]) -> tuple[float, float, float]:
    if values.size == 0:
        return math.nan, math.nan, math.nan
    p50, p99 = np.percentile(values, (50, 99))
    return float(p50), float(p99), float(values.max())


def _json_number(value: float | int | str | None) -> float | int | str | None:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
