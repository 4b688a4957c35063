"""The Controller protocol and the optional interfaces a controller may declare (a design
period, per-tick diagnostics); the capabilities it may require are in ``roboctl.capability``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol, runtime_checkable

from roboctl.capability import Capability, describe_missing
from roboctl.types import FloatArray, Reference, RobotState, TorqueCommand

__all__ = [
    "Capability",
    "Controller",
    "PeriodBound",
    "ReportsDiagnostics",
    "describe_missing",
]


@runtime_checkable
class Controller(Protocol):
    """Maps ``(RobotState, Reference)`` to joint torques.

    A controller owns its model and its internal memory (integrators, estimates), nothing
    else: it never touches the plant. ``reset`` clears the memory and must be idempotent;
    ``compute`` is called once per control tick. ``requires`` is per instance: a wrapper or a
    composition computes its own from what it wraps.
    """

    @property
    def requires(self) -> Capability:
        """What this controller needs from the setup (checked before its first tick)."""
        ...

    @property
    def dof(self) -> int:
        """Number of joints the controller commands."""
        ...

    def reset(self, state: RobotState) -> None:
        """Clear internal memory and check ``state`` matches the controller's robot."""
        ...

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """Joint torques [N·m] for this tick."""
        ...


@runtime_checkable
class PeriodBound(Protocol):
    """A controller designed for one control period (a discretised integrator, a synthesis
    at a sampling time, a policy trained at a rate): it must run at exactly that period."""

    @property
    def control_period(self) -> float:
        """The period [s] the law was designed for."""
        ...


@runtime_checkable
class ReportsDiagnostics(Protocol):
    """A controller with per-tick internal series worth logging (parameter estimates, the
    sliding variable, ...): one row per ``compute`` call since the last ``reset``."""

    def diagnostics(self) -> Mapping[str, FloatArray]:
        """Internal series by name, each of shape (ticks, ...), in the law's own units (e.g.
        parameter estimates [kg, kg·m, kg·m²], a sliding variable [rad/s])."""
        ...
