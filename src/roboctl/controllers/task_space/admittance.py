"""Admittance control: a compliant reference shaper composed with any inner tool loop."""

from __future__ import annotations

from roboctl.controllers.controller import Capability, Controller
from roboctl.controllers.references import task_reference
from roboctl.controllers.task_space.admittance_shaper import AdmittanceGains, AdmittanceShaper
from roboctl.controllers.task_space.task_axes import TaskAxes
from roboctl.errors import RoboctlError
from roboctl.types import Reference, RobotState, TaskReference, TorqueCommand

_LAW = "AdmittanceController"


class AdmittanceController:
    """Rewrites the tool reference by an admittance, then lets ``inner`` track it.

    Each tick, :class:`AdmittanceShaper` turns the desired tool reference ``x_d`` (the
    :class:`~roboctl.types.TaskReference`'s pose, twist and acceleration) and the measured
    wrench ``F_ext`` (``state.wrench``) into the compliant reference ``x_c`` with
    ``M_d ë + D_d ė + K_d e = F_ext``, ``e = x_c − x_d``; ``inner`` — any task-space position
    controller, e.g. a stiff :class:`CartesianImpedanceController` or an operational-space
    loop — receives the same state and the TaskReference with ``x_c`` in place of ``x_d``
    (posture, wrench and normal unchanged). The robot is as compliant as the admittance where
    the inner loop tracks ``x_c`` well, so the inner loop should be an order of magnitude
    stiffer (faster) than ``K_d / M_d``.

    The admittance regulates the pose: the *measured* wrench drives ``x_c``, a desired
    ``ref.wrench`` is not used.

    Task axes: with ``axes=TaskAxes.POSITION`` only the tool point is compliant (the shaper's
    linear block, driven by the measured force; ``x_c`` keeps the desired orientation). The
    inner loop has task axes of its own: give it ``TaskAxes.POSITION`` too where the arm
    cannot control its orientation (fewer than six joints), or keep it ``FULL`` for a tool
    that is compliant in position and stiff in orientation.

    Args:
        inner: The tool-tracking controller; it must require a task reference.
        gains: The admittance of the compliant reference.
        control_period: Controller period [s] (the shaper integrates over it).
        axes: The compliant task coordinates: the full pose (default) or the position only.
    """

    def __init__(
        self,
        inner: Controller,
        gains: AdmittanceGains,
        control_period: float,
        *,
        axes: TaskAxes = TaskAxes.FULL,
    ) -> None:
        if not isinstance(inner, Controller):
            raise TypeError(f"inner must be a Controller, got {type(inner).__name__}")
        if Capability.TASK_REFERENCE not in inner.requires:
            raise TypeError(
                f"inner must be a task-space controller (requires TASK_REFERENCE), got "
                f"{type(inner).__name__}, which requires {inner.requires}; wrap e.g. a "
                "CartesianImpedanceController or an OperationalSpaceController"
            )
        self.inner = inner
        self.shaper = AdmittanceShaper(gains, control_period, axes=axes)
        self.axes = self.shaper.axes
        self.gains = gains
        self._compliant: TaskReference | None = None

    @property
    def requires(self) -> Capability:
        """What the inner loop needs, plus the measured wrench and a task reference."""
        return self.inner.requires | Capability.FT_SENSOR | Capability.TASK_REFERENCE

    @property
    def dof(self) -> int:
        """Number of joints (the inner controller's)."""
        return self.inner.dof

    @property
    def compliant_reference(self) -> TaskReference | None:
        """The tool reference ``x_c`` handed to the inner loop at the last tick."""
        return self._compliant

    def reset(self, state: RobotState) -> None:
        """Reset the inner controller and start the compliant reference on the desired one."""
        self.inner.reset(state)
        self.shaper.reset()
        self._compliant = None

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """The inner controller's torques [N·m] for the compliant tool reference;
        MissingTaskReference for anything but a TaskReference."""
        task = task_reference(ref, _LAW)
        wrench = state.wrench
        if wrench is None:
            raise RoboctlError(
                f"{_LAW} needs the tool wrench in RobotState.wrench, got None; fit the plant "
                "with a ForceTorqueSensor or run a MomentumObserver in an EstimatorPipeline"
            )
        compliant = self.shaper.update(task, wrench)
        self._compliant = compliant
        return self.inner.compute(state, compliant)
