"""One point of a sweep: the scenario fields it changes, its stable id, the scenario it runs."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from typing import Any, NamedTuple

from roboctl.experiments.scenario import Scenario

#: Hex digits of the run id (64 bits: a collision within a million runs has odds ~3e-8).
RUN_ID_LENGTH = 16


class SweepPoint(NamedTuple):
    """One run of a sweep.

    Attributes:
        position: Index in the sweep's expansion order (grid, then draws, then seeds).
        run_id: :func:`run_id` of ``overrides``: stable across processes, machines and runs.
        overrides: Dotted scenario path -> value, canonical (as the validated scenario holds it:
            ``1`` for a float field reads ``1.0``, enums as their values).
        scenario: The validated scenario this point runs.
    """

    position: int
    run_id: str
    overrides: dict[str, Any]
    scenario: Scenario

    @property
    def controller(self) -> str:
        """Registered name of the point's controller (the summary groups by it)."""
        return self.scenario.law


def run_id(overrides: Mapping[str, Any]) -> str:
    """Stable id of a run: a SHA-256 prefix of its overrides as canonical JSON.

    Keys are sorted and floats written with ``repr`` (exact round trip), so the id does not
    depend on the order of a sweep file's axes nor on the process that computes it.
    """
    text = json.dumps(dict(overrides), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:RUN_ID_LENGTH]
