"""Admittance control: a compliant reference shaper composed with any inner tool loop."""

from __future__ import annotations

from typing import ClassVar

from roboctl.controllers.controller import Capability, Controller
from roboctl.controllers.task_space.admittance_shaper import AdmittanceGains, AdmittanceShaper
from roboctl.controllers.task_space.missing_task_reference import task_of
from roboctl.errors import RoboctlError
from roboctl.types import CartesianReference, Reference, RobotState, TorqueCommand

_LAW = "AdmittanceController"


class AdmittanceController:
    """Rewrites the tool reference by an admittance, then lets ``inner`` track it.

    Each tick, :class:`AdmittanceShaper` turns the desired tool reference ``x_d`` and the
    measured wrench ``F_ext`` (``state.wrench``) into the compliant reference ``x_c`` with
    ``M_d ë + D_d ė + K_d e = F_ext``, ``e = x_c − x_d``; ``inner`` — any task-space position
    controller: a stiff :class:`CartesianImpedanceController`, an operational-space or
    computed-torque loop — receives the same state and the reference with ``task = x_c``. The
    robot is as compliant as the admittance where the inner loop tracks ``x_c`` well, so the
    inner loop should be an order of magnitude stiffer (faster) than ``K_d / M_d``.

    ``requires`` is ``inner.requires | FT_SENSOR`` on each instance (the class attribute is
    what the shaper alone needs: the wrench).

    Args:
        inner: The tool-tracking controller.
        gains: The admittance of the compliant reference.
        control_period: Controller period [s] (the shaper integrates over it).
    """

    requires: ClassVar[Capability] = Capability.FT_SENSOR

    def __init__(self, inner: Controller, gains: AdmittanceGains, control_period: float) -> None:
        if not isinstance(inner, Controller):
            raise TypeError(f"inner must be a Controller, got {type(inner).__name__}")
        self.inner = inner
        self.shaper = AdmittanceShaper(gains, control_period)
        self.gains = gains
        # The protocol declares `requires` per class; a composition needs what its part needs,
        # so the instance shadows the class value (the runtime reads `controller.requires`).
        object.__setattr__(self, "requires", Capability.FT_SENSOR | inner.requires)
        self._compliant: CartesianReference | None = None

    @property
    def dof(self) -> int:
        """Number of joints (the inner controller's)."""
        return self.inner.dof

    @property
    def compliant_reference(self) -> CartesianReference | None:
        """The tool reference ``x_c`` handed to the inner loop at the last tick."""
        return self._compliant

    def reset(self, state: RobotState) -> None:
        """Reset the inner controller and start the compliant reference on the desired one."""
        self.inner.reset(state)
        self.shaper.reset()
        self._compliant = None

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """The inner controller's torques [N·m] for the compliant tool reference."""
        task = task_of(ref, _LAW)
        wrench = state.wrench
        if wrench is None:
            raise RoboctlError(
                f"{_LAW} needs the tool wrench in RobotState.wrench, got None; fit the plant "
                "with a ForceTorqueSensor or run a MomentumObserver in an EstimatorPipeline"
            )
        compliant = self.shaper.update(task, wrench)
        self._compliant = compliant
        return self.inner.compute(state, Reference(ref.t, ref.q, ref.v, ref.a, compliant))
