"""Capabilities: what a controller requires of a setup, and what a setup's parts provide."""

from __future__ import annotations

import enum


class Capability(enum.Flag):
    """What a controller needs from the setup, and what the parts of a setup provide.

    A :class:`~roboctl.experiments.setup.Setup` (and the engine) checks, before the first
    tick, that the controller's ``requires`` is covered by what the model, the plant, the
    estimator and the reference provide.
    """

    NONE = 0
    MODEL = enum.auto()
    """A rigid-body model of the robot (every setup has one)."""
    FT_SENSOR = enum.auto()
    """A measured or estimated external wrench in ``RobotState.wrench`` (a plant's F/T sensor
    or an estimator's momentum observer)."""
    JOINT_REFERENCE = enum.auto()
    """A joint reference (:class:`~roboctl.types.JointReference`) every tick."""
    TASK_REFERENCE = enum.auto()
    """A tool reference (:class:`~roboctl.types.TaskReference`) every tick."""
    CONTACT_TARGET = enum.auto()
    """A tool reference that carries a contact normal and a desired wrench (a contact task)."""


#: Where each capability comes from, for the message when one is missing.
CAPABILITY_SOURCES: dict[Capability, str] = {
    Capability.MODEL: "a robot model",
    Capability.FT_SENSOR: (
        "a force/torque sensor on the plant (a contact task fits one) or a momentum observer "
        "in the estimator"
    ),
    Capability.JOINT_REFERENCE: "a joint trajectory (reference.task = 'none')",
    Capability.TASK_REFERENCE: "a task-space task (reference.task = 'line', 'circle' or 'press')",
    Capability.CONTACT_TARGET: (
        "a contact task whose reference carries the surface normal and the desired force "
        "(reference.task = 'press')"
    ),
}


def describe_missing(missing: Capability) -> str:
    """``missing`` in words, each capability with what would provide it."""
    parts = [
        f"{flag.name} (from {CAPABILITY_SOURCES[flag]})"
        for flag in Capability
        if flag and flag in missing and flag.name is not None
    ]
    return "; ".join(parts)
