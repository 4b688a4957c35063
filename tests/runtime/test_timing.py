"""Timing statistics: closed-form cases of period error, compute time, misses and overruns."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from roboctl.runtime.timing import TIMING_KEYS, TimingRecorder, TimingStatistics


def recorder_with(starts, computes, deadlines, rate_hz=1000.0):
    recorder = TimingRecorder("servo", rate_hz, len(starts) + 2)
    for start, compute, deadline in zip(starts, computes, deadlines, strict=True):
        recorder.record(start, start + compute, deadline)
    return recorder


def test_period_error_compute_and_overruns_in_closed_form():
    # 1 kHz nominal: periods of 1000, 1010, 990 and 3000 µs (two cycles skipped).
    starts = np.cumsum([0, 1_000_000, 1_010_000, 990_000, 3_000_000])
    computes = [10_000, 20_000, 30_000, 40_000, 1_500_000]  # the last ends past its deadline
    deadlines = [s + 1_000_000 for s in starts]
    timing = recorder_with(starts, computes, deadlines).summary(scheduled=7, real_time=True)
    errors_us = np.array([0.0, 10.0, 10.0, 2000.0])
    assert timing.ticks == 5
    assert timing.deadline_misses == 2  # seven scheduled, five ran
    assert timing.overruns == 1
    assert timing.period_error_us_p50 == pytest.approx(np.percentile(errors_us, 50))
    assert timing.period_error_us_p99 == pytest.approx(np.percentile(errors_us, 99))
    assert timing.period_error_us_max == pytest.approx(2000.0)
    assert timing.compute_us_p50 == pytest.approx(30.0)
    assert timing.compute_us_max == pytest.approx(1500.0)
    assert timing.compute_us_p99 == pytest.approx(np.percentile([10, 20, 30, 40, 1500], 99))


def test_simulated_time_has_zero_period_error():
    starts = [0, 5_000, 7_000]  # wall starts are irregular when running as fast as possible
    timing = recorder_with(starts, [100] * 3, [s + 1_000_000 for s in starts]).summary(
        scheduled=3, real_time=False
    )
    assert timing.period_error_us_max == 0.0
    assert timing.deadline_misses == 0


def test_a_single_run_has_no_period_and_serialises_as_null():
    timing = recorder_with([0], [100], [1_000_000]).summary(scheduled=1, real_time=True)
    assert math.isnan(timing.period_error_us_p50)
    assert timing.to_dict()["period_error_us_p50"] is None
    assert timing.to_dict()["compute_us_p99"] == pytest.approx(0.1)


def test_statistics_dictionary_has_the_overall_keys_and_each_layer():
    servo = recorder_with([0, 1_000_000], [100, 200], [1_000_000, 2_000_000])
    motion = TimingRecorder("motion", 100.0, 1)
    motion.record(0, 50, 10_000_000)
    stats = TimingStatistics(
        real_time=True,
        pacing="BUSY_WAIT",
        base_rate_hz=1000.0,
        duration_s=0.002,
        wall_time_s=0.0021,
        overall=servo.summary(scheduled=2, real_time=True),
        layers=(motion.summary(scheduled=1, real_time=True), servo.summary(scheduled=2,
                real_time=True)),
    )  # fmt: skip
    result = stats.to_dict()
    assert set(TIMING_KEYS) <= set(result)
    assert list(result["layers"]) == ["motion", "servo"]
    assert set(TIMING_KEYS) <= set(result["layers"]["motion"])
    json.dumps(result, allow_nan=False)  # strict JSON: no NaN anywhere
    assert stats.layer("motion").ticks == 1
    with pytest.raises(KeyError, match="layers: motion, servo"):
        stats.layer("planning")
