"""The reference a law tracks, checked: a joint law needs a JointReference, a task-space law a
TaskReference, and the other kind is a one-line error naming the law and the remedy."""

from __future__ import annotations

from roboctl.errors import RoboctlError
from roboctl.types import JointReference, Reference, TaskReference


class WrongReference(RoboctlError, ValueError):
    """A controller got the other kind of reference than the one it tracks.

    Attributes:
        law: Name of the controller.
        got: Type name of the reference it got (e.g. ``"TaskReference"``).
    """

    def __init__(self, law: str, got: str, needs: str) -> None:
        self.law = law
        self.got = got
        super().__init__(f"{law} needs {needs}, got a {got}")


class MissingJointReference(WrongReference):
    """A joint-space controller got a reference that is not a
    :class:`~roboctl.types.JointReference`."""

    def __init__(self, law: str, got: str) -> None:
        super().__init__(
            law,
            got,
            "a joint reference (a JointReference: q, v, a per joint); give it a joint "
            "trajectory (reference.task = 'none' in a scenario) or pick a task-space controller",
        )


class MissingTaskReference(WrongReference):
    """A task-space controller got a reference that is not a
    :class:`~roboctl.types.TaskReference`."""

    def __init__(self, law: str, got: str) -> None:
        super().__init__(
            law,
            got,
            "a task reference (a TaskReference: tool pose, twist, posture); give it a "
            "TaskSpaceTrajectory(cartesian, posture) in Python, reference.task = 'line', "
            "'circle' or 'press' in a scenario",
        )


def joint_reference(ref: Reference, law: str) -> JointReference:
    """``ref`` itself if it is a JointReference, else MissingJointReference naming ``law``."""
    if isinstance(ref, JointReference):
        return ref
    raise MissingJointReference(law, type(ref).__name__)


def task_reference(ref: Reference, law: str) -> TaskReference:
    """``ref`` itself if it is a TaskReference, else MissingTaskReference naming ``law``."""
    if isinstance(ref, TaskReference):
        return ref
    raise MissingTaskReference(law, type(ref).__name__)
