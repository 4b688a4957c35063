"""Pacer strategies (on an injected clock) and the real-time process settings."""

from __future__ import annotations

import gc
import logging
import os

import numpy as np
import pytest

from roboctl.capability import Capability
from roboctl.runtime import pacing
from roboctl.runtime.executor import LayerRole, MultiRateExecutor, ScheduledLayer
from roboctl.runtime.pacing import (
    HYBRID_SPIN_NS,
    Pacer,
    PacingStrategy,
    RealTimeOptions,
    real_time_process,
    rt_throttling_share,
)
from roboctl.types import RobotState, SensorReading, TorqueCommand


class ManualClock:
    """A clock that advances 100 ns per reading; sleeping jumps it forward (deterministic)."""

    def __init__(self) -> None:
        self.now = 0
        self.reads = 0
        self.sleeps: list[float] = []

    def __call__(self) -> int:
        self.reads += 1
        self.now += 100
        return self.now

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.now += round(seconds * 1e9)


@pytest.mark.parametrize("strategy", list(PacingStrategy))
def test_every_strategy_returns_at_or_after_the_deadline(strategy):
    clock = ManualClock()
    pacer = Pacer(strategy, clock_ns=clock, sleep=clock.sleep)
    for deadline in (1_000_000, 2_000_000, 2_500_000):
        woke = pacer.wait_until(deadline)
        assert woke >= deadline
        assert woke == clock.now  # the reading it returns is the clock's, not a guess


def test_busy_wait_never_sleeps_and_sleep_never_spins():
    clock = ManualClock()
    Pacer(PacingStrategy.BUSY_WAIT, clock_ns=clock, sleep=clock.sleep).wait_until(1_000_000)
    assert clock.sleeps == []
    assert clock.reads >= 1_000_000 // 100  # it spun on the clock all the way
    clock = ManualClock()
    Pacer(PacingStrategy.SLEEP, clock_ns=clock, sleep=clock.sleep).wait_until(1_000_000)
    assert clock.sleeps == [pytest.approx((1_000_000 - 100) * 1e-9)]
    assert clock.reads == 2  # before and after the one sleep


def test_hybrid_sleeps_to_the_spin_margin_then_spins():
    clock = ManualClock()
    pacer = Pacer(PacingStrategy.HYBRID, clock_ns=clock, sleep=clock.sleep)
    pacer.wait_until(1_000_000)
    assert clock.sleeps == [pytest.approx((1_000_000 - HYBRID_SPIN_NS - 100) * 1e-9)]
    assert clock.reads >= HYBRID_SPIN_NS // 100  # the last 200 µs spun
    clock = ManualClock()
    pacer = Pacer(PacingStrategy.HYBRID, clock_ns=clock, sleep=clock.sleep)
    pacer.wait_until(HYBRID_SPIN_NS // 2)  # already inside the margin: spin only
    assert clock.sleeps == []


def test_a_past_deadline_returns_at_once():
    for strategy in PacingStrategy:
        clock = ManualClock()
        clock.now = 5_000_000
        pacer = Pacer(strategy, clock_ns=clock, sleep=clock.sleep)
        assert pacer.wait_until(1_000_000) == 5_000_100
        assert clock.sleeps == []


def test_the_real_clock_is_paced_past_the_deadline():
    pacer = Pacer(PacingStrategy.HYBRID)
    deadline = pacer.clock_ns() + 1_000_000
    assert pacer.wait_until(deadline) >= deadline


def test_options_are_validated():
    with pytest.raises(ValueError, match=r"1\.\.99"):
        RealTimeOptions(fifo_priority=0)
    with pytest.raises(ValueError, match=r"1\.\.99"):
        RealTimeOptions(fifo_priority=True)
    with pytest.raises(ValueError, match="non-empty tuple"):
        RealTimeOptions(cpu_affinity=())
    with pytest.raises(TypeError, match="BUSY_WAIT, SLEEP, HYBRID"):
        RealTimeOptions(pacing="busy")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="PacingStrategy"):
        Pacer("sleep")  # type: ignore[arg-type]


def test_gc_is_paused_and_restored_even_on_error():
    assert gc.isenabled()
    seen = []

    def failing_run() -> None:
        with real_time_process(RealTimeOptions()) as applied:
            seen.append((applied.gc_paused, gc.isenabled()))
            raise RuntimeError("a layer failed")

    with pytest.raises(RuntimeError, match="a layer failed"):
        failing_run()
    assert seen == [(True, False)]
    assert gc.isenabled()
    with real_time_process(RealTimeOptions(pause_gc=False)) as applied:
        assert not applied.gc_paused
        assert gc.isenabled()


def test_refused_settings_warn_and_the_run_goes_on(monkeypatch, caplog):
    def refuse(*args):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(pacing.os, "sched_setscheduler", refuse)
    monkeypatch.setattr(pacing.os, "sched_setaffinity", refuse)
    with caplog.at_level(logging.WARNING, logger="roboctl.runtime.pacing"):
        options = RealTimeOptions(fifo_priority=10, cpu_affinity=(0,))
        with real_time_process(options) as applied:
            assert applied.fifo_priority is None
            assert applied.cpu_affinity is None
    messages = [r.getMessage() for r in caplog.records]
    assert any("SCHED_FIFO priority 10 not applied" in m for m in messages)
    assert any("CPU affinity [0] not applied" in m for m in messages)
    assert all("\n" not in m for m in messages)


def test_missing_os_support_warns(monkeypatch, caplog):
    monkeypatch.delattr(pacing.os, "sched_setscheduler")  # as on macOS and Windows
    monkeypatch.delattr(pacing.os, "sched_getaffinity")
    with caplog.at_level(logging.WARNING, logger="roboctl.runtime.pacing"):
        options = RealTimeOptions(fifo_priority=10, cpu_affinity=(0,))
        with real_time_process(options) as applied:
            assert applied == (None, None, True)
    assert len(caplog.records) == 2


class _Probe:
    """Servo layer that records the scheduling policy, affinity and gc state while running."""

    def __init__(self) -> None:
        self.seen: set[tuple[int, int, frozenset[int], bool]] = set()

    def reset(self, state: RobotState) -> None:
        """Nothing to clear."""

    def update(self, t: float, state: RobotState, upstream: object) -> TorqueCommand:
        policy = os.sched_getscheduler(0)
        priority = os.sched_getparam(0).sched_priority
        self.seen.add((policy, priority, frozenset(os.sched_getaffinity(0)), gc.isenabled()))
        return TorqueCommand(tau=np.zeros(1))


class _Rest:
    dof, timestep = 1, 1e-3
    provides = Capability.NONE

    def reset(self, q, v=None) -> SensorReading:
        return SensorReading(t=0.0, q=np.zeros(1), v=np.zeros(1), tau_applied=np.zeros(1))

    def step(self, tau, substeps: int = 1) -> SensorReading:
        return self.reset(0.0)


def test_fifo_and_affinity_are_applied_during_the_run_and_restored(caplog):
    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    cpus_before = os.sched_getaffinity(0)
    cpu = min(cpus_before)
    probe = _Probe()
    executor = MultiRateExecutor(_Rest(), [ScheduledLayer(LayerRole.SERVO, probe, 1000.0)])
    # SLEEP pacing: a SCHED_FIFO task that sleeps is never throttled and starves no one.
    options = RealTimeOptions(pacing=PacingStrategy.SLEEP, fifo_priority=10, cpu_affinity=(cpu,))
    with caplog.at_level(logging.WARNING, logger="roboctl.runtime.pacing"):
        result = executor.run(0.05, q0=np.zeros(1), real_time=options)
    applied = result.applied
    assert applied is not None
    if applied.fifo_priority is not None:  # permitted here (root, or CAP_SYS_NICE)
        assert {(p, prio) for p, prio, _, _ in probe.seen} == {(os.SCHED_FIFO, 10)}
    else:  # refused: said so, and ran under the normal scheduler
        assert "SCHED_FIFO" in caplog.text
        assert {p for p, _, _, _ in probe.seen} == {before[0]}
    if applied.cpu_affinity is not None:
        assert {cpus for _, _, cpus, _ in probe.seen} == {frozenset({cpu})}
    else:
        assert "CPU affinity" in caplog.text
    assert {enabled for *_, enabled in probe.seen} == {False}  # gc paused during the run
    assert result.to_dict()["fifo_priority"] == applied.fifo_priority
    # Everything restored afterwards.
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
    assert os.sched_getaffinity(0) == cpus_before
    assert gc.isenabled()


def test_rt_throttling_share_is_a_fraction_or_unknown():
    share = rt_throttling_share()
    assert share is None or 0.0 < share <= 1.0
