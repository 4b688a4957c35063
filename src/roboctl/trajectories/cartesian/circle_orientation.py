"""How the tool's orientation behaves along a circular path."""

from __future__ import annotations

from enum import Enum


class CircleOrientation(Enum):
    """Orientation law of :class:`CircleTrajectory`."""

    FIXED = "fixed"
    """The tool keeps its start rotation throughout (zero angular velocity)."""

    TANGENT = "tangent"
    """The tool turns about the circle's axis with the point, so its orientation relative to
    the tangent and radial directions stays constant (angular velocity ``θ̇ n``)."""
