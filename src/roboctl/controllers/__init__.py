"""Control laws behind one protocol; string names live only in the registry."""

from roboctl.controllers.controller import Capability, Controller
from roboctl.controllers.gains import PDGains
from roboctl.controllers.joint.adaptive import (
    AdaptedParameters,
    AdaptiveController,
    AdaptiveGains,
    ParameterMap,
    slotine_li_regressor,
)
from roboctl.controllers.joint.computed_torque import (
    ComputedTorqueController,
    ComputedTorqueGains,
)
from roboctl.controllers.joint.hinf import HInfinityController, HInfinityDesign, HInfinitySynthesis
from roboctl.controllers.joint.pd_gravity import FrictionVelocity, PDGravityController
from roboctl.controllers.joint.pid import AntiWindup, PIDController, PIDGains
from roboctl.controllers.joint.sliding_mode import (
    SlidingModeController,
    SlidingModeGains,
    SwitchingFunction,
)
from roboctl.controllers.registry import CONTROLLERS, build_controller, controller_entry

__all__ = [
    "CONTROLLERS",
    "AdaptedParameters",
    "AdaptiveController",
    "AdaptiveGains",
    "AntiWindup",
    "Capability",
    "ComputedTorqueController",
    "ComputedTorqueGains",
    "Controller",
    "FrictionVelocity",
    "HInfinityController",
    "HInfinityDesign",
    "HInfinitySynthesis",
    "PDGains",
    "PDGravityController",
    "PIDController",
    "PIDGains",
    "ParameterMap",
    "SlidingModeController",
    "SlidingModeGains",
    "SwitchingFunction",
    "build_controller",
    "controller_entry",
    "slotine_li_regressor",
]
