"""Control laws behind one protocol; string names live only in the registry."""

from roboctl.controllers.controller import Capability, Controller
from roboctl.controllers.gains import PDGains
from roboctl.controllers.joint.pd_gravity import PDGravityController
from roboctl.controllers.registry import CONTROLLERS, build_controller, controller_entry

__all__ = [
    "CONTROLLERS",
    "Capability",
    "Controller",
    "PDGains",
    "PDGravityController",
    "build_controller",
    "controller_entry",
]
