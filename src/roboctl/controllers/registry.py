"""Controllers by name, for scenario files and the CLI (the only place names are strings).

Each entry builds its law with default gains for the robot at hand; a scenario or the command
line may override individual gains by name (``--gain kp=400``). Overrides are checked against
the law's gain fields, so a typo is an error listing the valid names, never silently ignored.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NamedTuple, TypeVar

import numpy as np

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
from roboctl.controllers.joint.ilc import LearnedFeedforwardController
from roboctl.controllers.joint.joint_impedance import JointImpedanceController, JointImpedanceGains
from roboctl.controllers.joint.mpc import MPCController, MPCSettings
from roboctl.controllers.joint.pd_gravity import PDGravityController
from roboctl.controllers.joint.pid import PIDController, PIDGains
from roboctl.controllers.joint.sliding_mode import SlidingModeController, SlidingModeGains
from roboctl.controllers.task_space.admittance import AdmittanceController
from roboctl.controllers.task_space.admittance_shaper import AdmittanceGains
from roboctl.controllers.task_space.cartesian_impedance import (
    CartesianImpedanceController,
    CartesianImpedanceGains,
    CoriolisCompensation,
)
from roboctl.controllers.task_space.hybrid_force_position import (
    HybridForcePositionController,
    HybridGains,
)
from roboctl.controllers.task_space.impedance import ImpedanceController, ImpedanceGains
from roboctl.controllers.task_space.operational_space import (
    OperationalSpaceController,
    OperationalSpaceGains,
)
from roboctl.errors import InvalidGains, UnknownName
from roboctl.models.friction import JointFriction
from roboctl.models.robot_model import RobotModel

GainSet = TypeVar("GainSet")
#: A gain override: one number for every joint (or axis), or one value per joint.
GainValue = float | Sequence[float]


class BuildContext(NamedTuple):
    """What a registry entry may use to build its controller.

    Attributes:
        model: The controller's model of the robot.
        control_period: Controller period [s].
        gains: Gain overrides by field name (a scalar applies to every joint).
        friction: The robot's published friction law, for laws that compensate it.
        target_force: Desired contact force [N] for force-controlling laws.
        surface_normal: Contact surface normal (world) for force-controlling laws.
        policy: Path of a trained policy (``roboctl train --out``) for the ``policy`` law.
    """

    model: RobotModel
    control_period: float = 1e-3
    gains: Mapping[str, GainValue] = {}
    friction: JointFriction | None = None
    target_force: float = 10.0
    surface_normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    policy: str = ""


class ControllerEntry(NamedTuple):
    """A registered controller.

    Attributes:
        name: Registry name.
        summary: One line on the law.
        build: Builds the controller from a :class:`BuildContext`.
        task_space: Whether the law tracks a tool reference (``Reference.task``) rather than
            joint positions.
    """

    name: str
    summary: str
    build: Callable[[BuildContext], Controller]
    task_space: bool = False


def with_overrides(defaults: GainSet, overrides: Mapping[str, GainValue]) -> GainSet:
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


def _ilc(context: BuildContext) -> Controller:
    # One trial's view: PD + gravity plus a (still empty) learned feed-forward table; the
    # trial-to-trial learning is runtime.run_trials' job.
    feedback = _pd_gravity(context)
    table = np.zeros((1, context.model.dof))
    return LearnedFeedforwardController(feedback, table, context.control_period)


def _cartesian_impedance(context: BuildContext) -> Controller:
    gains = with_overrides(CartesianImpedanceGains.defaults(context.model), context.gains)
    return CartesianImpedanceController(context.model, gains)


def _impedance(context: BuildContext) -> Controller:
    gains = with_overrides(ImpedanceGains.defaults(context.model), context.gains)
    return ImpedanceController(context.model, gains)


def _joint_impedance(context: BuildContext) -> Controller:
    gains = with_overrides(JointImpedanceGains.defaults(context.model), context.gains)
    return JointImpedanceController(context.model, gains)


def _admittance(context: BuildContext) -> Controller:
    # A stiff inner Cartesian impedance tracks the compliant reference the shaper produces.
    inner = CartesianImpedanceController(
        context.model,
        CartesianImpedanceGains.critically_damped(
            context.model, translational_stiffness=2e4, rotational_stiffness=1e3
        ),
        coriolis=CoriolisCompensation.CORIOLIS,
    )
    gains = with_overrides(AdmittanceGains.defaults(context.model), context.gains)
    return AdmittanceController(inner, gains, context.control_period)


def _osc(context: BuildContext) -> Controller:
    # ω = 20 rad/s on every task axis, but ω·dt ≤ 0.05 for slow control loops.
    omega = min(20.0, 0.05 / context.control_period)
    gains = OperationalSpaceGains.from_natural_frequency(omega)
    return OperationalSpaceController(context.model, with_overrides(gains, context.gains))


def _mpc(context: BuildContext) -> Controller:
    # iLQR, 20 knots × 10 ms, re-solved every 10 ticks (100 Hz), affine policy in between.
    settings = with_overrides(MPCSettings.defaults(context.model), context.gains)
    return MPCController(context.model, settings, control_period=context.control_period)


def _policy(context: BuildContext) -> Controller:
    if not context.policy:
        raise ValueError(
            "controller 'policy' needs the folder a `roboctl train --out DIR` run wrote: "
            "pass --policy DIR (scenario: controller.policy)"
        )
    from roboctl.learning import PolicyController  # needs the rl extra

    controller: Controller = PolicyController.load(context.policy, model=context.model)
    period = controller.control_period  # type: ignore[attr-defined]
    if abs(period - context.control_period) > 1e-12:
        raise ValueError(
            f"the policy was trained at a control period of {period:g} s; set the run's "
            f"control period to it (--control-period {period:g})"
        )
    return controller


def _hybrid(context: BuildContext) -> Controller:
    gains = with_overrides(HybridGains.defaults(context.model), context.gains)
    return HybridForcePositionController(
        context.model,
        gains,
        control_period=context.control_period,
        normal=context.surface_normal,
        target_force=context.target_force,
    )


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
        ControllerEntry(
            "ilc",
            "iterative learning control: learned feed-forward over PD + gravity (--trials)",
            _ilc,
        ),
        ControllerEntry("mpc", "model predictive control (iLQR, receding horizon)", _mpc),
        ControllerEntry(
            "policy", "a trained RL policy (--policy DIR; needs the rl extra)", _policy
        ),
        ControllerEntry("joint_impedance", "joint PD+ impedance", _joint_impedance),
        ControllerEntry(
            "cartesian_impedance",
            "Cartesian spring–damper + gravity, null-space posture (no F/T sensor)",
            _cartesian_impedance,
            True,
        ),
        ControllerEntry(
            "impedance", "target impedance with the full model and F/T", _impedance, True
        ),
        ControllerEntry(
            "admittance", "admittance shaper around a stiff Cartesian impedance", _admittance, True
        ),
        ControllerEntry(
            "osc", "operational space (Khatib) with a null-space posture task", _osc, True
        ),
        ControllerEntry("hybrid", "hybrid force/position (Raibert–Craig)", _hybrid, True),
    )
}


def task_space_controllers() -> tuple[str, ...]:
    """Names of the registered laws that track a tool reference."""
    return tuple(name for name, entry in CONTROLLERS.items() if entry.task_space)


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
    gains: Mapping[str, GainValue] | None = None,
    friction: JointFriction | None = None,
    target_force: float = 10.0,
    surface_normal: tuple[float, float, float] = (0.0, 0.0, 1.0),
    policy: str = "",
) -> Controller:
    """The controller called ``name`` for ``model``, default gains unless overridden.

    Args:
        name: Registry name (see ``CONTROLLERS``).
        model: The controller's model.
        control_period: Controller period [s].
        gains: Gain overrides by field name.
        friction: Friction law available for compensation.
        target_force: Desired contact force [N] for force-controlling laws.
        surface_normal: Contact surface normal (world) for force-controlling laws.
        policy: Path of a trained policy for the ``policy`` law.

    Raises:
        UnknownName: For an unknown controller or gain name.
        InvalidGains: For a gain value the law rejects.
    """
    entry = controller_entry(name)
    context = BuildContext(
        model, control_period, dict(gains or {}), friction, target_force, surface_normal, policy
    )
    try:
        return entry.build(context)
    except TypeError as e:  # a gain value of the wrong kind (e.g. a string)
        raise InvalidGains(", ".join(sorted(context.gains)) or name, str(e)) from e
