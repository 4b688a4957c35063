"""The error raised when a force-controlling law gets a task reference without a contact target."""

from __future__ import annotations

from roboctl.errors import RoboctlError


class MissingContactTarget(RoboctlError, ValueError):
    """A :class:`~roboctl.types.TaskReference` without the ``normal`` or the ``wrench`` that a
    force-controlling law regulates to (or with a zero normal, which gives no direction).

    Attributes:
        law: Name of the controller that needed the contact target.
        missing: The absent fields, among ``"normal"`` and ``"wrench"``.
    """

    def __init__(self, law: str, missing: tuple[str, ...], *, got: str = "no") -> None:
        self.law = law
        self.missing = missing
        fields = " and ".join(f"TaskReference.{name}" for name in missing)
        super().__init__(
            f"{law} needs a contact target, got {got} {fields}; give the trajectory the surface "
            "normal and the desired wrench, e.g. TaskSpaceTrajectory(cartesian, posture, "
            "wrench=[0, 0, 10, 0, 0, 0], normal=[0, 0, 1]) to press with 10 N on a +z table"
        )
