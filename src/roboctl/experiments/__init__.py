"""Experiments: metrics of closed-loop runs (scenarios, sweeps and reports come later)."""

from roboctl.experiments.metrics import RunSummary, summarize

__all__ = ["RunSummary", "summarize"]
