"""Wall-clock pacing: how a real-time loop waits for its next deadline, and the process
settings (SCHED_FIFO, CPU affinity, a paused garbage collector) that a real-time run may ask
the operating system for.

Measured on the development machine — a 2-core Linux 6.18 VM shared with other users, CPython
3.11 — with a bare loop at 1 kHz for 10 s (``benchmarks/bench_realtime.py``, section b). The
quietest runs (1-minute load ≈ 1.2, the loop itself included), then the median of three
runs under load (1.8–2.5); period error is ``|actual period − 1 ms|``, misses of 10 000 ticks:

========================== ========== ========== ========== ========= ==================
pacing                     p50 [µs]   p99 [µs]   misses     wake-up   loaded: misses,
                                                            p99 [µs]  p99 [µs]
========================== ========== ========== ========== ========= ==================
BUSY_WAIT                  0.016      3.6        0–1        0.06      1318, 3470
HYBRID (sleep, then spin)  0.017      420–920    36–136     140       136, 300
SLEEP (``time.sleep``)     7.8–15     290–560    57–135     230       91, 324
BUSY_WAIT + SCHED_FIFO 10  0.02       4–180      452–474    0.1–160   472, 13
========================== ========== ========== ========== ========= ==================

What the issue states, checked: a bare busy-wait loop under the normal scheduler wakes within
0.06 µs of its deadline 99 % of the time, with a median period error of 0.02 µs and no (or
one) miss in 10 s — on a machine nobody else is using; the p99 period error reached 3.6 µs
here because the machine is never quite idle. ``time.sleep`` wakes ~90–100 µs late (timer
slack plus wake-up latency) and misses tens to hundreds of deadlines. Busy-waiting under
SCHED_FIFO is throttled by the kernel — RT throttling (``sched_rt_runtime_us`` 950 000 of
every 1 000 000) parks a task that never yields for 50 ms each second: ~470 misses in 10 s,
whatever the load. :data:`DEFAULT_PACING` is therefore BUSY_WAIT under the normal scheduler.
Under load a busy-waiter is the first to be preempted (for whole scheduler slices, ~3–4 ms):
on a shared machine HYBRID or SLEEP miss far fewer deadlines. SCHED_FIFO with HYBRID or SLEEP
pacing yields every period, so it is not throttled: at load 2.3, 69 (HYBRID) and 44 (SLEEP)
misses in 10 s against 2 848 for a plain busy-wait in the same minute — the rest is the VM's
host taking the virtual CPU away, which no guest setting prevents.
"""

from __future__ import annotations

import enum
import gc
import logging
import math
import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import NamedTuple

logger = logging.getLogger(__name__)

#: HYBRID sleeps until this long before the deadline [ns], then spins: longer than the
#: wake-up latency of ``time.sleep`` on Linux (timer slack 50 µs + scheduling).
HYBRID_SPIN_NS = 200_000


class PacingStrategy(enum.Enum):
    """How a real-time loop waits for the next tick's deadline."""

    BUSY_WAIT = "busy_wait"
    """Spin on ``time.perf_counter_ns`` until the deadline: the most precise, burns a core."""
    SLEEP = "sleep"
    """``time.sleep`` until the deadline: cheap, but wakes ~tens of µs late and jitters."""
    HYBRID = "hybrid"
    """Sleep until :data:`HYBRID_SPIN_NS` before the deadline, then spin."""


#: The default pacing: the most precise under the normal scheduler (see the module docstring).
DEFAULT_PACING = PacingStrategy.BUSY_WAIT


class Pacer:
    """Waits until a deadline on a monotonic clock, by one :class:`PacingStrategy`.

    Args:
        strategy: How to wait.
        clock_ns: Monotonic clock [ns]; ``time.perf_counter_ns`` unless a test injects one.
        spin_ns: For HYBRID, how long before the deadline to stop sleeping and spin [ns].
        sleep: Sleeps for a number of seconds; ``time.sleep`` unless a test injects one.
    """

    def __init__(
        self,
        strategy: PacingStrategy = DEFAULT_PACING,
        *,
        clock_ns: Callable[[], int] = time.perf_counter_ns,
        spin_ns: int = HYBRID_SPIN_NS,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not isinstance(strategy, PacingStrategy):
            raise TypeError(
                f"strategy must be a PacingStrategy ({', '.join(s.name for s in PacingStrategy)})"
                f", got {strategy!r}"
            )
        if spin_ns < 0:
            raise ValueError(f"spin_ns must be a non-negative number of nanoseconds, got {spin_ns}")
        self.strategy = strategy
        self.clock_ns = clock_ns
        self.spin_ns = int(spin_ns)
        self.sleep = sleep

    def wait_until(self, deadline_ns: int) -> int:
        """Return once ``clock_ns() >= deadline_ns`` (at once if it already is); returns the
        clock reading [ns] at wake-up.

        SLEEP may return a little before the deadline when ``time.sleep`` wakes early on a
        coarse clock; it never spins.
        """
        clock = self.clock_ns
        now = clock()
        strategy = self.strategy
        if strategy is PacingStrategy.SLEEP:
            if now < deadline_ns:
                self.sleep((deadline_ns - now) * 1e-9)
                now = clock()
            return now
        if strategy is PacingStrategy.HYBRID:
            sleep_until = deadline_ns - self.spin_ns
            if now < sleep_until:
                self.sleep((sleep_until - now) * 1e-9)
                now = clock()
        while now < deadline_ns:
            now = clock()
        return now


@dataclass(frozen=True, kw_only=True)
class RealTimeOptions:
    """How to run in wall-clock real time.

    Every process setting is best effort: where the operating system refuses it (no
    permission, not Linux) the run goes on without it after a ``logging.warning``.

    Attributes:
        pacing: How to wait for each tick's deadline.
        fifo_priority: Run the calling thread under SCHED_FIFO at this priority (1–99 on
            Linux) during the run; ``None`` keeps the normal scheduler. Beware: a busy-waiting
            SCHED_FIFO loop is throttled by the kernel (see the module docstring).
        cpu_affinity: Pin the process to these CPUs during the run; ``None`` leaves it alone.
        pause_gc: Disable the cyclic garbage collector during the run (restored after), so
            that a collection does not land in a tick.
    """

    pacing: PacingStrategy = DEFAULT_PACING
    fifo_priority: int | None = None
    cpu_affinity: tuple[int, ...] | None = None
    pause_gc: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.pacing, PacingStrategy):
            raise TypeError(
                f"pacing must be a PacingStrategy ({', '.join(s.name for s in PacingStrategy)})"
                f", got {self.pacing!r}"
            )
        priority = self.fifo_priority
        if priority is not None and (isinstance(priority, bool) or not 1 <= priority <= 99):
            raise ValueError(
                f"fifo_priority must be an integer in 1..99 (or None for the normal "
                f"scheduler), got {priority!r}"
            )
        cpus = self.cpu_affinity
        if cpus is not None and (not cpus or any(c < 0 for c in cpus)):
            raise ValueError(
                f"cpu_affinity must be a non-empty tuple of CPU indices (or None), got {cpus!r}"
            )


class AppliedRealTime(NamedTuple):
    """The process settings a real-time run actually got (what the OS allowed).

    Attributes:
        fifo_priority: SCHED_FIFO priority in force, or ``None`` (normal scheduler).
        cpu_affinity: CPUs the process was pinned to, or ``None`` (unchanged).
        gc_paused: Whether the garbage collector was disabled.
    """

    fifo_priority: int | None
    cpu_affinity: tuple[int, ...] | None
    gc_paused: bool


@contextmanager
def real_time_process(options: RealTimeOptions) -> Iterator[AppliedRealTime]:
    """Apply ``options``' process settings for the duration of a ``with`` block, restoring
    the previous scheduler, affinity and garbage-collector state on exit (even on error).

    Yields:
        What was applied; settings the OS refused are ``None``/``False`` there, with a
        ``logging.warning`` each.
    """
    restore: list[Callable[[], None]] = []
    try:
        priority = _apply_fifo(options.fifo_priority, restore)
        cpus = _apply_affinity(options.cpu_affinity, restore)
        gc_paused = False
        if options.pause_gc and gc.isenabled():
            gc.disable()
            restore.append(gc.enable)
            gc_paused = True
        elif options.pause_gc:
            gc_paused = True  # already disabled by the caller; leave it so
        yield AppliedRealTime(priority, cpus, gc_paused)
    finally:
        for undo in reversed(restore):
            undo()


def _apply_fifo(priority: int | None, restore: list[Callable[[], None]]) -> int | None:
    if priority is None:
        return None
    try:
        old_policy = os.sched_getscheduler(0)
        old_param = os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError) as e:  # not Linux, or no CAP_SYS_NICE / RLIMIT_RTPRIO
        logger.warning(
            "SCHED_FIFO priority %d not applied (%s); running under the normal scheduler",
            priority,
            e,
        )
        return None

    def undo() -> None:
        try:
            os.sched_setscheduler(0, old_policy, old_param)
        except OSError as e:
            logger.warning("could not restore the scheduling policy (%s)", e)

    restore.append(undo)
    return priority


def _apply_affinity(
    cpus: tuple[int, ...] | None, restore: list[Callable[[], None]]
) -> tuple[int, ...] | None:
    if cpus is None:
        return None
    try:
        old = os.sched_getaffinity(0)
        os.sched_setaffinity(0, cpus)
    except (AttributeError, OSError, ValueError) as e:  # not Linux, no such CPU, no permission
        logger.warning("CPU affinity %s not applied (%s); running on any CPU", list(cpus), e)
        return None

    def undo() -> None:
        try:
            os.sched_setaffinity(0, old)
        except OSError as e:
            logger.warning("could not restore the CPU affinity (%s)", e)

    restore.append(undo)
    return tuple(sorted(cpus))


def rt_throttling_share() -> float | None:
    """Share of each period the kernel lets real-time tasks run (``sched_rt_runtime_us /
    sched_rt_period_us``, e.g. 0.95), 1.0 if unlimited, ``None`` where it cannot be read."""
    try:
        with open("/proc/sys/kernel/sched_rt_runtime_us") as f:
            runtime = int(f.read())
        with open("/proc/sys/kernel/sched_rt_period_us") as f:
            period = int(f.read())
    except (OSError, ValueError):
        return None
    return 1.0 if runtime < 0 else runtime / period if period > 0 else math.nan
