"""The TimeScaling protocol: a scalar path parameter ``s(t)`` that runs from 0 to 1."""

from __future__ import annotations

from typing import Protocol, runtime_checkable


@runtime_checkable
class TimeScaling(Protocol):
    """A monotone time law ``s: [0, T] → [0, 1]`` with ``s(0) = 0`` and ``s(T) = 1``.

    A geometric path ``x(s)`` becomes a trajectory ``x(s(t))``; its velocity is
    ``x'(s) ṡ`` and its acceleration ``x''(s) ṡ² + x'(s) s̈`` (chain rule). Outside ``[0, T]``
    the scaling holds its end values at rest: ``s = 0`` before, ``s = 1`` after,
    ``ṡ = s̈ = 0``.
    """

    @property
    def duration(self) -> float:
        """Time ``T`` [s] the scaling takes to go from 0 to 1."""
        ...

    def evaluate(self, t: float) -> tuple[float, float, float]:
        """``(s, ṡ [1/s], s̈ [1/s²])`` at time ``t`` [s] from the start of the scaling."""
        ...
