"""Controllers by name, for scenario files and the CLI (the only place names are strings).

Each entry builds its law with default gains for the robot at hand; a scenario or the command
line may override individual gains by name (``--gain kp=400``). Overrides are checked against
the law's gain fields, so a typo is an error listing the valid names, never silently ignored.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any, NamedTuple, TypeVar

from roboctl.controllers.controller import Controller
from roboctl.controllers.gains import PDGains
from roboctl.controllers.joint.adaptive import (
    AdaptedParameters,
    AdaptiveController,
    AdaptiveGains,
)
from roboctl.controllers.joint.computed_torque import (
    ComputedTorqueController,
    ComputedTorqueGains,
)
from roboctl.controllers.joint.hinf import HInfinityController, HInfinityDesign
from roboctl.controllers.joint.pd_gravity import PDGravityController
from roboctl.controllers.joint.pid import PIDController, PIDGains
from roboctl.controllers.joint.sliding_mode import SlidingModeController, SlidingModeGains
from roboctl.errors import InvalidGains, UnknownName
from roboctl.models.friction import JointFriction
from roboctl.models.robot_model import RobotModel

GainSet = TypeVar("GainSet")


class BuildContext(NamedTuple):
    """What a registry entry may use to build its controller.

    Attributes:
        model: The controller's model of the robot.
        control_period: Controller period [s].
        gains: Gain overrides by field name (a scalar applies to every joint).
        friction: The robot's published friction law, for laws that compensate it.
    """

    model: RobotModel
    control_period: float = 1e-3
    gains: Mapping[str, float] = {}
    friction: JointFriction | None = None


class ControllerEntry(NamedTuple):
    """A registered controller.

    Attributes:
        name: Registry name.
        summary: One line on the law.
        build: Builds the controller from a :class:`BuildContext`.
    """

    name: str
    summary: str
    build: Callable[[BuildContext], Controller]


def with_overrides(defaults: GainSet, overrides: Mapping[str, float]) -> GainSet:
    """``defaults`` with the named fields replaced; the gain set's own validation runs again.

    Raises:
        UnknownName: For a name that is not a field of the gain set (the fields are listed).
    """
    if not overrides:
        return defaults
    if not dataclasses.is_dataclass(defaults) or isinstance(defaults, type):
        raise TypeError(f"gain overrides need a dataclass instance, got {defaults!r}")
    names = [f.name for f in dataclasses.fields(defaults) if f.init]
    for name in overrides:
        if name not in names:
            raise UnknownName(f"gain for {type(defaults).__name__}", name, names)
    changes: dict[str, Any] = dict(overrides)
    return dataclasses.replace(defaults, **changes)


def _pd_gravity(context: BuildContext) -> Controller:
    # ω = 20 rad/s per joint: stiff enough to track, slow enough for 1 kHz (ω·dt = 0.02).
    gains = PDGains.critically_damped(context.model, natural_frequency=20.0)
    return PDGravityController(context.model, with_overrides(gains, context.gains))


def _pid(context: BuildContext) -> Controller:
    gains = with_overrides(PIDGains.defaults(context.model), context.gains)
    return PIDController(context.model, gains, control_period=context.control_period)


def _computed_torque(context: BuildContext) -> Controller:
    gains = with_overrides(ComputedTorqueGains.defaults(context.model), context.gains)
    return ComputedTorqueController(context.model, gains, friction=context.friction)


def _sliding_mode(context: BuildContext) -> Controller:
    gains = with_overrides(SlidingModeGains.defaults(context.model), context.gains)
    return SlidingModeController(context.model, gains)


def _adaptive(context: BuildContext) -> Controller:
    # Payload adaptation: the arm's own parameters stay known, the tool load is learned.
    gains = with_overrides(AdaptiveGains.defaults(context.model), context.gains)
    return AdaptiveController(
        context.model,
        gains,
        control_period=context.control_period,
        adapted=AdaptedParameters.PAYLOAD,
    )


def _hinf(context: BuildContext) -> Controller:
    # ωb = 20 rad/s PD inner loop + H∞ outer loop; one synthesis shared by all joints.
    design = with_overrides(HInfinityDesign.defaults(context.model), context.gains)
    return HInfinityController(context.model, design, control_period=context.control_period)


CONTROLLERS: dict[str, ControllerEntry] = {
    entry.name: entry
    for entry in (
        ControllerEntry("pid", "independent-joint PID with anti-windup", _pid),
        ControllerEntry("pd_gravity", "PD + gravity compensation", _pd_gravity),
        ControllerEntry(
            "computed_torque", "computed torque (inverse dynamics, one RNEA)", _computed_torque
        ),
        ControllerEntry("sliding_mode", "sliding mode with a boundary layer", _sliding_mode),
        ControllerEntry(
            "adaptive", "Slotine–Li adaptive computed torque (payload parameters)", _adaptive
        ),
        ControllerEntry(
            "hinf", "computed torque + PD inner loop + H∞ mixed-sensitivity outer loop", _hinf
        ),
    )
}


def controller_entry(name: str) -> ControllerEntry:
    """The registry entry called ``name``; UnknownName lists the known ones."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise UnknownName("controller", name, CONTROLLERS) from None


def build_controller(
    name: str,
    model: RobotModel,
    *,
    control_period: float = 1e-3,
    gains: Mapping[str, float] | None = None,
    friction: JointFriction | None = None,
) -> Controller:
    """The controller called ``name`` for ``model``, default gains unless overridden.

    Args:
        name: Registry name (see ``CONTROLLERS``).
        model: The controller's model.
        control_period: Controller period [s].
        gains: Gain overrides by field name.
        friction: Friction law available for compensation.

    Raises:
        UnknownName: For an unknown controller or gain name.
        InvalidGains: For a gain value the law rejects.
    """
    entry = controller_entry(name)
    context = BuildContext(model, control_period, dict(gains or {}), friction)
    try:
        return entry.build(context)
    except TypeError as e:  # a gain value of the wrong kind (e.g. a string)
        raise InvalidGains(", ".join(sorted(context.gains)) or name, str(e)) from e
