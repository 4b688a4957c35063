"""The NullSpaceTask protocol: a secondary objective expressed as a joint torque ``τ₀``."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from roboctl.models.robot_model import DynamicsTerms
from roboctl.types import FloatArray, RobotState, TaskReference


@runtime_checkable
class NullSpaceTask(Protocol):
    """A secondary objective of a redundant arm, as a joint torque ``τ₀`` [N·m].

    The operational-space controller sums the tasks' torques and projects the sum with the
    dynamically consistent null-space projector ``N = I − Jᵀ J̄ᵀ``, so a task can never
    disturb the tool's acceleration; it only shapes the self-motion. A task receives the
    dynamics already computed for this tick (``terms``; it must not evaluate the model at
    another state) and the tick's :class:`~roboctl.types.TaskReference` (``ref.posture`` is the
    joint posture a posture task pulls toward). Tasks hold no memory: the same inputs give the
    same torque.
    """

    @property
    def dof(self) -> int:
        """Number of joints the task is written for."""
        ...

    def torque(self, terms: DynamicsTerms, state: RobotState, ref: TaskReference) -> FloatArray:
        """``τ₀`` (n,) [N·m] before projection, a new array the caller may modify."""
        ...
