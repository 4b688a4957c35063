"""The robustness picture of a sweep: quantiles of every metric, per controller.

A run record's metrics are ``summarize(log, model).to_dict()``: the names of
:class:`~roboctl.experiments.metrics.Metrics`, labelled in the table by
:data:`~roboctl.experiments.metrics.METRIC_LABELS`. Flags (``compute_exceeds_period``) are not
quantiled; counts are, as numbers.

Quantiles are order statistics (numpy's ``inverted_cdf``: the smallest value with at least
that fraction of runs at or below it), not interpolations, so they are values some run
actually had and an infinite metric (an unsettled run) stays infinite instead of turning NaN.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from rich.markup import escape
from rich.table import Table

from roboctl.experiments.metrics import METRIC_LABELS
from roboctl.experiments.sweep_record import RunRecord

#: The quantiles reported [fraction of runs]: min, p5, median, p95, max.
QUANTILES = (0.0, 0.05, 0.5, 0.95, 1.0)


class MetricQuantiles(NamedTuple):
    """One metric over one controller's finished runs.

    Attributes:
        controller: Registered controller name.
        metric: Metric name (a :class:`~roboctl.experiments.metrics.Metrics` field, unit in
            its name; or another key the run reported, e.g. a per-trial figure).
        runs: Runs that reported this metric.
        minimum: Smallest value.
        p5: 5th percentile.
        p50: Median.
        p95: 95th percentile.
        maximum: Largest value.
    """

    controller: str
    metric: str
    runs: int
    minimum: float
    p5: float
    p50: float
    p95: float
    maximum: float


@dataclass(frozen=True, kw_only=True)
class SweepSummary:
    """Quantiles of each scalar metric per controller, and each controller's failed runs.

    Attributes:
        rows: One row per (controller, metric), controllers in first-seen order, metrics in
            the order the runs report them.
        runs: Runs per controller (finished or failed).
        failed: Failed runs (e.g. diverged simulations) per controller.
    """

    rows: tuple[MetricQuantiles, ...]
    runs: Mapping[str, int]
    failed: Mapping[str, int]

    @classmethod
    def from_groups(cls, groups: Mapping[str, Sequence[RunRecord]]) -> SweepSummary:
        """Summarise runs grouped by controller name.

        List-valued metrics (per-trial curves) and non-numbers are left out of the quantiles.
        """
        rows: list[MetricQuantiles] = []
        for controller, records in groups.items():
            values: dict[str, list[float]] = {}
            for record in records:
                for key, value in record.metrics.items():
                    if isinstance(value, int | float) and not isinstance(value, bool):
                        values.setdefault(key, []).append(float(value))
            for key, samples in values.items():
                q = np.quantile(np.asarray(samples), QUANTILES, method="inverted_cdf")
                rows.append(MetricQuantiles(controller, key, len(samples), *map(float, q)))
        return cls(
            rows=tuple(rows),
            runs={c: len(r) for c, r in groups.items()},
            failed={c: sum(r.failed for r in records) for c, records in groups.items()},
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain data: ``{controller: {"runs", "failed", "metrics": {metric: {p5, ...}}}}``."""
        data: dict[str, Any] = {
            c: {"runs": n, "failed": self.failed[c], "metrics": {}} for c, n in self.runs.items()
        }
        for row in self.rows:
            data[row.controller]["metrics"][row.metric] = {
                "runs": row.runs,
                "min": row.minimum,
                "p5": row.p5,
                "p50": row.p50,
                "p95": row.p95,
                "max": row.maximum,
            }
        return data

    def table(self, title: str = "sweep: metric quantiles per controller") -> Table:
        """A rich table: per controller (with its run and failure counts), p5 / p50 / p95 of
        each metric by its label (min and max are in :meth:`to_dict`; the table fits 80
        columns)."""
        table = Table(title=title)
        table.add_column("controller", overflow="fold")
        table.add_column("metric", no_wrap=True)
        for column in ("p5", "p50", "p95"):
            table.add_column(column, justify="right", no_wrap=True)
        for controller in self.runs:
            rows = [row for row in self.rows if row.controller == controller]
            label = f"{controller}\n{self.runs[controller]} runs"
            if self.failed[controller]:
                label += f", {self.failed[controller]} failed"
            if not rows:  # every run failed: no metric rows to carry the counts
                table.add_row(escape(label), "-", "-", "-", "-", end_section=True)
            for i, row in enumerate(rows):
                table.add_row(
                    escape(label) if i == 0 else "",
                    # "[rad]" in a label would otherwise be read as markup.
                    escape(METRIC_LABELS.get(row.metric, row.metric)),
                    *(_number(x) for x in (row.p5, row.p50, row.p95)),
                    end_section=i == len(rows) - 1,
                )
        return table


def _number(value: float) -> str:
    if not math.isfinite(value):
        return str(value)
    return f"{value:.4g}"
