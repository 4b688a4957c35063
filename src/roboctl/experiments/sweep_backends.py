"""Where a sweep's runs execute: a local process pool (default), a Ray cluster, or batched
simulations in this process.

The pool and Ray run the same function, :func:`execute_point`, on the same validated
scenarios, and runs are deterministic given their scenario, so a sweep gives the same metrics
on either (the wall-clock ones aside). The batch backend runs points that share a robot, a
law and the structural settings as one batched simulation with the same records, and the
rest through :func:`execute_point` (see :mod:`roboctl.experiments.sweep_batch`). Only the
parent process writes results; workers return them.

Ray is an optional extra (``pip install 'roboctl[distributed]'``) and is imported only when
the Ray backend is used. Every node of a cluster needs roboctl installed in the Python that
Ray runs (the same version as the driver's).
"""

from __future__ import annotations

import enum
import importlib
import itertools
import logging
import multiprocessing
import os
import threading
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from typing import Any

from roboctl.errors import RoboctlError
from roboctl.experiments.scenario import run_scenario
from roboctl.experiments.sweep_point import SweepPoint
from roboctl.experiments.sweep_record import RunRecord

#: The one-line remedy shown when the Ray backend is asked for without Ray installed.
RAY_INSTALL_HINT = "install the distributed extra: pip install 'roboctl[distributed]'"

#: How often a local pool worker checks that the sweep's process is still alive [s].
PARENT_POLL_S = 1.0

_log = logging.getLogger(__name__)


class SweepBackend(enum.Enum):
    """Where runs execute.

    Members:
        LOCAL: A pool of worker processes on this machine (``forkserver`` start method where
            the platform has it, else ``spawn``: never ``fork``, which copies the parent's
            threads and locks). Workers default to ``os.cpu_count()``; they exit by
            themselves within a second if the sweep's process is killed. As with any
            ``spawn``-style pool, a script that runs a sweep must guard its entry point
            with ``if __name__ == "__main__":`` (workers re-import the main module).
        RAY: Tasks on a Ray cluster: a local one started on demand, or the running cluster
            at ``address`` (e.g. ``ray://head:10001`` or ``auto``). If Ray is already
            initialised in this process, that session is used as it is. Workers default to
            the cluster's CPU count and bound the runs in flight.
        BATCH: In this process, one batched simulation per group of points that differ only
            in mass scale, payload, actuation delay and seed, every world stepped by one
            ``mujoco.rollout`` call per tick; points it cannot batch exactly run one by one
            through :func:`execute_point`, their records saying why
            (:attr:`~roboctl.experiments.sweep_record.RunRecord.fallback`). Takes no
            ``workers`` and no ``address``.
    """

    LOCAL = "local"
    RAY = "ray"
    BATCH = "batch"

    def check_request(self, *, workers: int | None, address: str | None) -> None:
        """ValueError (one line) unless this backend can take ``workers`` and ``address``
        (see :meth:`execute`); a sweep checks it before anything is written or run."""
        if self is SweepBackend.BATCH and workers is not None:
            raise ValueError(
                f"workers={workers} means nothing to the batch backend (it runs batched "
                "simulations in this process); drop workers or use the local backend"
            )
        if workers is not None and workers < 1:
            raise ValueError(f"workers must be a positive integer, got {workers}")
        if self is not SweepBackend.RAY and address is not None:
            raise ValueError(f"address {address!r} needs the ray backend, not {self.value}")

    def execute(
        self, points: Sequence[SweepPoint], *, workers: int | None, address: str | None = None
    ) -> Iterator[RunRecord]:
        """Run ``points`` and yield each run's record as soon as it finishes (any order).

        Closing the iterator early cancels the runs not yet started.

        Args:
            points: The runs.
            workers: Parallel runs at most; None for the backend's default.
            address: Ray cluster address (``RAY`` only; None starts or reuses a local one).

        Raises:
            ValueError: For ``workers < 1``, an address given to the local or batch backend,
                or workers given to the batch backend.
            ImportError: For the Ray backend without Ray installed.
        """
        self.check_request(workers=workers, address=address)
        if self is SweepBackend.BATCH:
            from roboctl.experiments.sweep_batch import execute_batched  # MuJoCo's rollout

            return execute_batched(points)
        if self is SweepBackend.LOCAL:
            return _execute_locally(points, workers or os.cpu_count() or 1)
        return _execute_on_ray(import_ray(), points, workers, address)


def execute_point(point: SweepPoint) -> RunRecord:
    """Run one point in this process; a roboctl error (e.g. divergence) becomes a failed record.

    Other exceptions are bugs and propagate, which stops the sweep.
    """
    start = time.perf_counter()
    try:
        metrics = run_scenario(point.scenario).metrics
    except RoboctlError as e:
        first_line = (str(e).splitlines() or [type(e).__name__])[0]
        return RunRecord(
            point.run_id,
            point.overrides,
            {},
            f"{type(e).__name__}: {first_line}",
            time.perf_counter() - start,
        )
    return RunRecord(
        point.run_id, point.overrides, dict(metrics), None, time.perf_counter() - start
    )


def _execute_locally(points: Sequence[SweepPoint], workers: int) -> Iterator[RunRecord]:
    if not points:
        return
    method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(points)),
        mp_context=multiprocessing.get_context(method),
        initializer=exit_with_parent,
        initargs=(os.getpid(),),
    )
    try:
        futures: list[Future[RunRecord]] = [pool.submit(execute_point, p) for p in points]
        for future in as_completed(futures):
            yield future.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def exit_with_parent(parent_pid: int) -> None:
    """Make a pool worker exit once the sweep's process is gone (e.g. killed with -9).

    A worker holds both ends of its task queue, so it never sees end-of-file when the parent
    dies: it would idle forever (and keep the forkserver alive). A daemon thread polls instead.
    """

    def watch() -> None:
        while True:
            time.sleep(PARENT_POLL_S)
            try:
                os.kill(parent_pid, 0)  # signal 0: only checks that the process exists
            except ProcessLookupError:
                os._exit(1)  # no cleanup to do: results are the parent's, and it is gone
            except PermissionError:  # pragma: no cover - the pid was reused by another user
                os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def import_ray() -> Any:
    """The ``ray`` module, or ImportError saying which extra installs it."""
    try:
        return importlib.import_module("ray")
    except ImportError as e:
        raise ImportError(f"the ray sweep backend needs Ray; {RAY_INSTALL_HINT}") from e


def _execute_on_ray(
    ray: Any, points: Sequence[SweepPoint], workers: int | None, address: str | None
) -> Iterator[RunRecord]:
    if not points:
        return
    started = not ray.is_initialized()
    if started:
        ray.init(address=address)
    elif address is not None:
        _log.warning("Ray is already initialised here; ignoring address %r", address)
    pending: dict[Any, SweepPoint] = {}
    try:
        limit = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        task = ray.remote(num_cpus=1)(execute_point)
        queue = iter(points)
        # A bounded number in flight: the scheduler is never flooded and `workers` is honoured.
        for point in itertools.islice(queue, limit):
            pending[task.remote(point)] = point
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for reference in ready:
                del pending[reference]
                record: RunRecord = ray.get(reference)
                for point in itertools.islice(queue, 1):
                    pending[task.remote(point)] = point
                yield record
    finally:
        for reference in pending:
            ray.cancel(reference)
        if started:
            ray.shutdown()
