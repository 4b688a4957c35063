"""The error raised when a task-space law is handed a reference without a tool target."""

from __future__ import annotations

from roboctl.errors import RoboctlError
from roboctl.types import CartesianReference, Reference


class MissingTaskReference(RoboctlError, ValueError):
    """A task-space controller got a :class:`~roboctl.types.Reference` whose ``task`` is None.

    Attributes:
        law: Name of the controller that needed the tool reference.
    """

    def __init__(self, law: str) -> None:
        self.law = law
        super().__init__(
            f"{law} needs a tool reference in Reference.task, got None; wrap the Cartesian "
            "trajectory as TaskSpaceTrajectory(cartesian, posture) (or PoseHold(pose))"
        )


def task_of(ref: Reference, law: str) -> CartesianReference:
    """``ref.task``, or MissingTaskReference naming ``law``."""
    task = ref.task
    if task is None:
        raise MissingTaskReference(law)
    return task
