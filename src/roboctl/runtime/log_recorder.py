"""The engine's recorder: the one writer of :class:`~roboctl.runtime.run_log.RunLog` rows.

One row per executed base tick, written before the plant steps. The row's applied torque
comes with the next row (the next reading carries it), or with :meth:`LogRecorder.close` at
the end of a stretch of ticks: the engine makes no call after a step.

The dense series live in one table allocated for the whole run, a contiguous block per series,
and a tick's row is copied into it by one compiled call. Nothing a part hands out is kept past
its tick (the allocator reuses the same few arrays while they are in the cache), and the log
at the end is views of the table, with no layout pass.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from roboctl._numba import kernel
from roboctl.errors import DimensionMismatch
from roboctl.runtime.run_log import RunLog
from roboctl.types import (
    FloatArray,
    JointReference,
    RobotState,
    SensorReading,
    TaskReference,
    TorqueCommand,
)

#: The table's series, in order. The first seven every log has (the reading, the reference,
#: the command and the applied torque); the true and the estimated state follow when they
#: differ from the reading.
_Q_MEASURED, _V_MEASURED, _Q_REF, _V_REF, _A_REF, _TAU, _TAU_APPLIED = range(7)
_ALWAYS = 7

#: What the sparse series keep a row at most [bytes]: a task reference with its pose, twist,
#: acceleration, posture, wrench and normal (about 1.1 kB), a tool wrench and an F/T reading
#: (176 bytes each, an array object and its allocation).
_SPARSE_ROW_BYTES = 1536.0


@kernel
def _write_row(
    table: FloatArray,
    k: int,
    q: FloatArray,
    v: FloatArray,
    q_ref: FloatArray,
    v_ref: FloatArray,
    a_ref: FloatArray,
    tau: FloatArray,
    applied: FloatArray,
) -> bool:
    """Row ``k`` of the first six series, and ``applied`` as row ``k - 1``'s applied torque
    (from the second row on); False, with nothing written, when an array's size is not the
    table's (compiled code does not check bounds). Each argument costs the call about 0.15
    µs inside a loop: the time of a row goes in a Python list instead."""
    n = table.shape[2]
    if not 0 <= k < table.shape[1]:
        return False
    # One by one: the arrays' types differ (a trajectory's samples are read-only).
    if q.shape[0] != n or v.shape[0] != n or q_ref.shape[0] != n or v_ref.shape[0] != n:
        return False
    if a_ref.shape[0] != n or tau.shape[0] != n or applied.shape[0] != n:
        return False
    for i in range(n):
        table[0, k, i] = q[i]
        table[1, k, i] = v[i]
        table[2, k, i] = q_ref[i]
        table[3, k, i] = v_ref[i]
        table[4, k, i] = a_ref[i]
        table[5, k, i] = tau[i]
    if k > 0:
        for i in range(n):
            table[_TAU_APPLIED, k - 1, i] = applied[i]
    return True


@kernel
def _write_pair(table: FloatArray, series: int, k: int, a: FloatArray, b: FloatArray) -> bool:
    """``a`` and ``b`` as row ``k`` of ``series`` and the one after it; False, with nothing
    written, when a size is not the table's."""
    n = table.shape[2]
    if not 0 <= k < table.shape[1] or a.shape[0] != n or b.shape[0] != n:
        return False
    for i in range(n):
        table[series, k, i] = a[i]
        table[series + 1, k, i] = b[i]
    return True


def check_log_fits(dof: int, ticks: int) -> None:
    """Refuse, before the run, a log larger than half the machine's memory (a duration of
    1e9 s would otherwise ask for terabytes): the table and the sparse series."""
    series = 14 * dof + 36  # the float columns of one RunLog row
    needed = (8.0 * series + _SPARSE_ROW_BYTES) * ticks
    try:
        memory = float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - no sysconf
        return
    if needed > memory / 2:
        raise ValueError(
            f"a log of {ticks:,} ticks needs {needed / 2**30:,.1f} GiB, more than half of this "
            f"machine's {memory / 2**30:,.1f} GiB; shorten the run or run it without a log"
        )


class LogRecorder:
    """Rows of one run, as the engine hands them over (see the module docstring).

    Args:
        dof: Joints of the plant.
        ticks: Most rows of the run.
        estimated: Whether an estimator stands between the readings and the layers (else the
            estimated series are the readings).
        truth: The plant's exact state, or ``None`` (then the true series are NaN).
        exact_readings: Whether the readings are the exact state (ideal sensors): the true
            series are then the readings, and ``truth`` is not called.
        tool_wrench: The true tool wrench, or ``None`` (then that series is NaN).
        prefault: Touch the whole table now (a real-time run), so that no tick pays the
            operating system's first touch of a page.
    """

    def __init__(
        self,
        dof: int,
        ticks: int,
        estimated: bool,
        truth: Callable[[], RobotState] | None,
        tool_wrench: Callable[[], FloatArray] | None,
        *,
        exact_readings: bool = False,
        prefault: bool = False,
    ) -> None:
        check_log_fits(dof, ticks)
        self.dof = dof
        self.estimated = estimated
        self._has_truth = truth is not None
        self._truth = None if exact_readings else truth
        self._tool_wrench = tool_wrench
        self._true_series = _ALWAYS if self._truth is not None else -1
        self._estimated_series = _ALWAYS + 2 * (self._truth is not None) if estimated else -1
        series = _ALWAYS + 2 * (self._truth is not None) + 2 * estimated
        self._table: FloatArray = np.empty((series, ticks, dof))
        if prefault:
            self._table.fill(np.nan)
        self._t: list[float] = []
        self._nan = np.full(dof, np.nan)
        self._zero = np.zeros(dof)
        self._rows = 0  # rows recorded
        self._open = False  # whether the last row waits for its applied torque
        self._closed: FloatArray | None = None  # the last row's, given by close()
        # Sparse series, as (row, value): at that row, or from that row on (the wrench).
        self._wrench: list[tuple[int, FloatArray]] = []
        self._last_wrench: FloatArray | None = None
        self._wrench_measured: list[tuple[int, FloatArray]] = []
        self._task: list[tuple[int, TaskReference]] = []

    @property
    def row(self) -> int:
        """Rows ended so far (a row ends when its applied torque has come)."""
        return self._rows - self._open

    def record(
        self,
        t: float,
        reading: SensorReading,
        state: RobotState,
        reference: Any,
        command: TorqueCommand,
    ) -> None:
        """The row of the tick at ``t``, before the plant steps."""
        k = self._rows
        kind = type(reference)
        if kind is JointReference:
            q_ref, v_ref, a_ref = reference.q, reference.v, reference.a
        elif kind is TaskReference:
            q_ref, v_ref, a_ref = reference.posture, self._zero, self._zero
            self._task.append((k, reference))
        else:
            q_ref = v_ref = a_ref = self._nan
        # The engine records again only after the last row's step went through: this
        # reading carries that step's applied torque (unless close() gave it), which goes in
        # with this row.
        closed = self._closed
        applied = reading.tau_applied if closed is None else closed
        q, v, tau = reading.q, reading.v, command.tau
        if not _write_row(self._table, k, q, v, q_ref, v_ref, a_ref, tau, applied):
            names = {"q": q, "v": v, "q_ref": q_ref, "v_ref": v_ref, "a_ref": a_ref, "tau": tau}
            self._refuse(k, {**names, "applied torque": applied})
        if self._truth is not None:
            true_state = self._truth()
            if not _write_pair(self._table, self._true_series, k, true_state.q, true_state.v):
                self._refuse(k, {"true q": true_state.q, "true v": true_state.v})
        if self.estimated and not _write_pair(
            self._table, self._estimated_series, k, state.q, state.v
        ):
            self._refuse(k, {"estimated q": state.q, "estimated v": state.v})
        self._t.append(t)
        self._rows = k + 1
        self._open = True
        self._closed = None
        if reading.wrench is not None:
            self._wrench_measured.append((k, reading.wrench))
        if self._tool_wrench is not None:
            wrench = self._tool_wrench()
            if wrench is not self._last_wrench:
                self._wrench.append((k, wrench))
                self._last_wrench = wrench

    def warm(
        self,
        reading: SensorReading,
        state: RobotState,
        references: Sequence[Any],
        command: TorqueCommand,
    ) -> None:
        """Record rows of these parts on a scratch table (this log is untouched), so that the
        compiled row writers have met their argument types before a real-time run starts."""
        scratch = LogRecorder(self.dof, len(references), self.estimated, self._truth, None)
        for k, reference in enumerate(references):
            scratch.record(k * 1e-3, reading, state, reference, command)

    def close(self, tau_applied: FloatArray) -> None:
        """End the last row with the torque the plant applied over its tick [N·m] (NaN when
        its step failed); nothing when it has ended. A row never closed (its step raised) is
        left out of the log."""
        if self._open:
            if np.shape(tau_applied) != (self.dof,):
                self._refuse(self._rows - 1, {"applied torque": tau_applied})
            self._closed = np.asarray(tau_applied, dtype=float)
            self._open = False

    def _refuse(self, k: int, arrays: Mapping[str, Any]) -> None:
        if k >= self._table.shape[1]:
            raise ValueError(f"the log holds {k} rows, its most; start the run with more ticks")
        for name, value in arrays.items():
            if np.shape(value) != (self.dof,):
                raise DimensionMismatch(f"{name} (tick {k})", (self.dof,), np.shape(value))
        raise RuntimeError(f"tick {k}: the log refused a row of the right sizes")  # a bug

    def finish(
        self,
        metadata: dict[str, Any],
        compute_s: FloatArray,
        diagnostics: Mapping[str, FloatArray],
    ) -> RunLog:
        """The log of the ended rows, with the servo layer's compute times [s]."""
        rows, table = self.row, self._table
        if rows and self._closed is not None:
            table[_TAU_APPLIED, rows - 1] = self._closed
        whole = rows == table.shape[1]

        def series(index: int, copy: bool = False) -> FloatArray:
            """One series' rows: a view of the table when the run filled it (a copy where
            another series shares the rows, or when only part of the table was used)."""
            if index < 0:
                return np.full((rows, self.dof), np.nan)
            block = table[index, :rows]
            return np.array(block) if copy or not whole else block

        if self._truth is not None:
            q, v = series(self._true_series), series(self._true_series + 1)
        elif self._has_truth:  # exact readings: the true state is what the sensors read
            q, v = series(_Q_MEASURED, copy=True), series(_V_MEASURED, copy=True)
        else:
            q, v = series(-1), series(-1)
        if self.estimated:
            q_estimated = series(self._estimated_series)
            v_estimated = series(self._estimated_series + 1)
        else:
            q_estimated = series(_Q_MEASURED, copy=True)
            v_estimated = series(_V_MEASURED, copy=True)

        def sparse(entries: list[tuple[int, FloatArray]], width: int, hold: bool) -> FloatArray:
            values = np.full((rows, width), np.nan)
            if not entries:
                return values
            ends = [k for k, _ in entries[1:]] + [rows] if hold else [k + 1 for k, _ in entries]
            for (k, value), end in zip(entries, ends, strict=True):
                values[k:end] = value
            return values

        task = self._task
        return RunLog(
            t=np.array(self._t[:rows], dtype=float),
            q=q,
            v=v,
            q_measured=series(_Q_MEASURED),
            v_measured=series(_V_MEASURED),
            q_estimated=q_estimated,
            v_estimated=v_estimated,
            q_ref=series(_Q_REF),
            v_ref=series(_V_REF),
            a_ref=series(_A_REF),
            tau=series(_TAU),
            tau_applied=series(_TAU_APPLIED),
            compute_time=np.asarray(compute_s[:rows], dtype=float),
            task_position_ref=sparse([(k, r.pose.translation) for k, r in task], 3, False),
            task_rotation_ref=sparse([(k, r.pose.rotation.ravel()) for k, r in task], 9, False),
            task_wrench_ref=sparse(
                [(k, r.wrench) for k, r in task if r.wrench is not None], 6, False
            ),
            task_normal=sparse([(k, r.normal) for k, r in task if r.normal is not None], 3, False),
            wrench=sparse(self._wrench, 6, True),
            wrench_measured=sparse(self._wrench_measured, 6, False),
            metadata=metadata,
            extras={name: np.asarray(value, dtype=float) for name, value in diagnostics.items()},
        )
