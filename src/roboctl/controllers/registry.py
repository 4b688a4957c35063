"""Controllers by name, for scenario files and the CLI (the only place names are strings)."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

from roboctl.controllers.controller import Controller
from roboctl.controllers.gains import PDGains
from roboctl.controllers.joint.pd_gravity import PDGravityController
from roboctl.errors import UnknownName
from roboctl.models.robot_model import RobotModel


class ControllerEntry(NamedTuple):
    """A registered controller.

    Attributes:
        name: Registry name.
        summary: One line on the law.
        build: Builds the controller with default gains for a model.
    """

    name: str
    summary: str
    build: Callable[[RobotModel], Controller]


def _pd_gravity(model: RobotModel) -> Controller:
    # ω = 20 rad/s per joint: stiff enough to track, slow enough for 1 kHz (ω·dt = 0.02).
    return PDGravityController(model, PDGains.critically_damped(model, natural_frequency=20.0))


CONTROLLERS: dict[str, ControllerEntry] = {
    entry.name: entry
    for entry in (ControllerEntry("pd_gravity", "PD + gravity compensation", _pd_gravity),)
}


def controller_entry(name: str) -> ControllerEntry:
    """The registry entry called ``name``; UnknownName lists the known ones."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise UnknownName("controller", name, CONTROLLERS) from None


def build_controller(name: str, model: RobotModel) -> Controller:
    """The controller called ``name`` with its default gains for ``model``."""
    return controller_entry(name).build(model)
