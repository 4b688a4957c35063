"""Which motion an episode asks for."""

from __future__ import annotations

import enum


class TaskKind(enum.Enum):
    """The reference a learning episode draws."""

    REACH = "reach"
    """Reach a joint target: a setpoint drawn around the home pose, from a start near home."""
    TRACK = "track"
    """Track a joint trajectory: one sinusoid per joint of drawn amplitude, frequency and
    phase, started on the reference."""
