"""One finished run of a sweep, as one line of the results file."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any, NamedTuple

#: Metric keys measured on the wall clock (controller compute time per tick and the overruns
#: it causes, real-time factor): they change from run to run of the same scenario with the
#: machine's load, so determinism checks (resume, backends) leave them out. Every other
#: metric is a function of the scenario.
WALL_CLOCK_METRIC_PREFIXES = ("compute_", "realtime_factor")


class RunRecord(NamedTuple):
    """A finished run: what it changed, what it measured, or why it failed.

    Attributes:
        run_id: Stable id of the run (:func:`roboctl.experiments.sweep_point.run_id`).
        overrides: Dotted scenario path -> value of this run.
        metrics: The run's flat metrics (``run_scenario(...).metrics``); empty if it failed.
        error: The one-line error of a failed run (e.g. the simulation diverged), else None.
        wall_s: Wall time of the run in its worker [s] (a batched run: its share of its
            batch's).
        fallback: Why the batch backend ran this point on its own (the process pool's way)
            instead of in a batched simulation; ``None`` otherwise (and on other backends).
    """

    run_id: str
    overrides: dict[str, Any]
    metrics: dict[str, Any]
    error: str | None = None
    wall_s: float = math.nan
    fallback: str | None = None

    @property
    def failed(self) -> bool:
        """Whether the run raised instead of finishing."""
        return self.error is not None

    def deterministic_metrics(self) -> dict[str, Any]:
        """The metrics minus the wall-clock ones (see :data:`WALL_CLOCK_METRIC_PREFIXES`)."""
        return {
            k: v for k, v in self.metrics.items() if not k.startswith(WALL_CLOCK_METRIC_PREFIXES)
        }

    def to_json(self) -> str:
        """One JSON line, no newline (``inf`` as ``Infinity``, as Python's json reads it)."""
        return json.dumps(self._asdict(), separators=(",", ":"))

    @classmethod
    def from_json(cls, line: str | bytes) -> RunRecord:
        """Parse a line written by :meth:`to_json`.

        Raises:
            ValueError: For a line that is not a complete run record.
        """
        data = json.loads(line)
        if not isinstance(data, Mapping):
            raise ValueError(f"expected a JSON object, got {type(data).__name__}")
        try:
            record = cls(
                run_id=data["run_id"],
                overrides=data["overrides"],
                metrics=data["metrics"],
                error=data.get("error"),
                wall_s=float(data.get("wall_s", math.nan)),
                fallback=data.get("fallback"),
            )
        except (KeyError, TypeError) as e:
            raise ValueError(f"missing or bad field {e}") from e
        if not isinstance(record.run_id, str) or not isinstance(record.metrics, Mapping):
            raise ValueError("run_id must be a string and metrics an object")
        return record
