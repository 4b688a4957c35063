"""Control laws behind one protocol; their string names live only in
``roboctl.experiments.registry``."""

from typing import TYPE_CHECKING

from roboctl._lazy import lazy_exports

if TYPE_CHECKING:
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
    )
    from roboctl.controllers.joint.hinf import (
        HInfinityController,
        HInfinityDesign,
        HInfinitySynthesis,
    )
    from roboctl.controllers.joint.pd_gravity import FrictionVelocity, PDGravityController
    from roboctl.controllers.joint.pid import AntiWindup, PIDController, PIDGains
    from roboctl.controllers.joint.sliding_mode import (
        SlidingModeController,
        SlidingModeGains,
        SwitchingFunction,
    )

__all__ = [
    "AdaptedParameters",
    "AdaptiveController",
    "AdaptiveGains",
    "AntiWindup",
    "Capability",
    "ComputedTorqueController",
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
    "slotine_li_regressor",
]

lazy_exports(__name__, __file__)
