"""Controllers by name, for scenario files and the CLI (the only place names are strings).

The registry lives with the experiments, where setups are built: the laws themselves know no
names.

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
)
from roboctl.controllers.joint.hinf import HInfinityController, HInfinityDesign
from roboctl.controllers.joint.ilc import LearnedFeedforwardController
from roboctl.controllers.joint.ilc_update import IterativeLearningUpdate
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
from roboctl.controllers.task_space.task_axes import TaskAxes, check_task_axes, default_task_axes
from roboctl.errors import InvalidGains, UnknownName
from roboctl.models.friction import JointFriction
from roboctl.models.robot_model import RobotModel

GainSet = TypeVar("GainSet")
#: Natural frequency [rad/s] of the registry's PD + gravity gains (and of ILC's feedback).
PD_NATURAL_FREQUENCY = 20.0
#: Trials iterative learning control runs unless told: enough for its error to fall an order
#: of magnitude on the default moves.
ILC_TRIALS = 5
#: A gain override: one number for every joint (or axis), one value per joint, or a matrix.
GainValue = float | Sequence[float] | Sequence[Sequence[float]]


class BuildContext(NamedTuple):
    """What a registry entry may use to build its controller.

    Attributes:
        model: The controller's model of the robot.
        control_period: Controller period [s].
        gains: Gain overrides by field name (a scalar applies to every joint).
        friction: The robot's published friction law, for laws that compensate it.
        policy: Path of a trained policy (``roboctl train --out``) for the ``policy`` law.
        task_axes: The task coordinates of a task-space law (full pose or position only);
            ``None`` picks :func:`default_task_axes` for the model (position only on arms
            with fewer than six joints). Joint-space laws ignore it.
    """

    model: RobotModel
    control_period: float = 1e-3
    gains: Mapping[str, GainValue] = {}
    friction: JointFriction | None = None
    policy: str = ""
    task_axes: TaskAxes | None = None

    @property
    def axes(self) -> TaskAxes:
        """The task axes a task-space entry builds its law with (``task_axes`` resolved)."""
        if self.task_axes is None:
            return default_task_axes(self.model.dof)
        return check_task_axes(self.task_axes)


class BuiltController(NamedTuple):
    """A controller as a registry entry built it.

    Attributes:
        controller: The law, ready to run.
        gains: The gain set it uses (defaults with the overrides applied), for writing the
            setup back to a scenario file; ``None`` for laws whose gains are not a gain set
            (a trained policy).
        learning: For laws that learn over repeated trials (iterative learning control), the
            trial-to-trial update; ``None`` otherwise.
    """

    controller: Controller
    gains: object | None
    learning: IterativeLearningUpdate | None = None


class ControllerEntry(NamedTuple):
    """A registered controller.

    Attributes:
        name: Registry name.
        summary: One line on the law.
        build: Builds the controller from a :class:`BuildContext`.
        task_space: Whether the law tracks a tool reference (a ``TaskReference``) rather than
            joint positions.
        needs_artifact: Whether the law needs a file made beforehand (a trained policy).
        learns: Whether the law learns over repeated trials (its setup runs ``trials`` of
            them; a comparison reports the last and discloses the rehearsal).
        default_trials: Trials a learning law runs when nothing says how many (``run``,
            ``compare`` and ``advise`` alike).
    """

    name: str
    summary: str
    build: Callable[[BuildContext], BuiltController]
    task_space: bool = False
    needs_artifact: bool = False
    learns: bool = False
    default_trials: int = 1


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


def _pd_gravity_gains(context: BuildContext) -> PDGains:
    # ω = 20 rad/s per joint: stiff enough to track, slow enough for 1 kHz (ω·dt = 0.02).
    gains = PDGains.critically_damped(context.model, natural_frequency=PD_NATURAL_FREQUENCY)
    return with_overrides(gains, context.gains)


def _pd_gravity(context: BuildContext) -> BuiltController:
    gains = _pd_gravity_gains(context)
    return BuiltController(PDGravityController(context.model, gains), gains)


def _pid(context: BuildContext) -> BuiltController:
    gains = with_overrides(PIDGains.defaults(context.model), context.gains)
    return BuiltController(
        PIDController(context.model, gains, control_period=context.control_period), gains
    )


def _computed_torque(context: BuildContext) -> BuiltController:
    gains = with_overrides(ComputedTorqueController.default_gains(context.model), context.gains)
    return BuiltController(
        ComputedTorqueController(context.model, gains, friction=context.friction), gains
    )


def _sliding_mode(context: BuildContext) -> BuiltController:
    gains = with_overrides(SlidingModeGains.defaults(context.model), context.gains)
    return BuiltController(SlidingModeController(context.model, gains), gains)


def _adaptive(context: BuildContext) -> BuiltController:
    # Payload adaptation: the arm's own parameters stay known, the tool load is learned.
    gains = with_overrides(AdaptiveGains.defaults(context.model), context.gains)
    controller = AdaptiveController(
        context.model,
        gains,
        control_period=context.control_period,
        adapted=AdaptedParameters.PAYLOAD,
    )
    return BuiltController(controller, gains)


def _hinf(context: BuildContext) -> BuiltController:
    # ωb = 20 rad/s PD inner loop + H∞ outer loop; one synthesis shared by all joints.
    design = with_overrides(HInfinityDesign.defaults(context.model), context.gains)
    return BuiltController(
        HInfinityController(context.model, design, control_period=context.control_period),
        design,
    )


def _ilc(context: BuildContext) -> BuiltController:
    # PD + gravity feedback plus a learned feed-forward table (empty before the first trial),
    # with the P-type update matched to the feedback's bandwidth; the trial-to-trial learning
    # is runtime.run_trials' job.
    gains = _pd_gravity_gains(context)
    feedback = PDGravityController(context.model, gains)
    table = np.zeros((1, context.model.dof))
    update = IterativeLearningUpdate.matched_to_pd(
        gains, natural_frequency=PD_NATURAL_FREQUENCY, control_period=context.control_period
    )
    controller = LearnedFeedforwardController(feedback, table, context.control_period)
    return BuiltController(controller, gains, update)


def _cartesian_impedance(context: BuildContext) -> BuiltController:
    axes = context.axes
    gains = with_overrides(
        CartesianImpedanceGains.defaults(context.model, axes=axes), context.gains
    )
    return BuiltController(CartesianImpedanceController(context.model, gains, axes=axes), gains)


def _impedance(context: BuildContext) -> BuiltController:
    gains = with_overrides(ImpedanceGains.defaults(context.model), context.gains)
    return BuiltController(ImpedanceController(context.model, gains, axes=context.axes), gains)


def _joint_impedance(context: BuildContext) -> BuiltController:
    gains = with_overrides(JointImpedanceGains.defaults(context.model), context.gains)
    return BuiltController(JointImpedanceController(context.model, gains), gains)


def _admittance(context: BuildContext) -> BuiltController:
    # A stiff inner Cartesian impedance tracks the compliant reference the shaper produces;
    # both on the same task axes.
    axes = context.axes
    inner = CartesianImpedanceController(
        context.model,
        CartesianImpedanceGains.critically_damped(
            context.model, translational_stiffness=2e4, rotational_stiffness=1e3, axes=axes
        ),
        coriolis=CoriolisCompensation.CORIOLIS,
        axes=axes,
    )
    gains = with_overrides(AdmittanceGains.defaults(context.model), context.gains)
    controller = AdmittanceController(inner, gains, context.control_period, axes=axes)
    return BuiltController(controller, gains)


def _osc(context: BuildContext) -> BuiltController:
    # ω = 20 rad/s on every task axis, but ω·dt ≤ 0.05 for slow control loops.
    omega = min(20.0, 0.05 / context.control_period)
    gains = with_overrides(OperationalSpaceGains.from_natural_frequency(omega), context.gains)
    return BuiltController(
        OperationalSpaceController(context.model, gains, axes=context.axes), gains
    )


def _mpc(context: BuildContext) -> BuiltController:
    # iLQR, 20 knots × 10 ms, re-solved every 10 ticks (100 Hz), affine policy in between.
    settings = with_overrides(MPCSettings.defaults(context.model), context.gains)
    return BuiltController(
        MPCController(context.model, settings, control_period=context.control_period), settings
    )


def _policy(context: BuildContext) -> BuiltController:
    if not context.policy:
        raise ValueError(
            "controller 'policy' needs the folder a `roboctl train --out DIR` run wrote: "
            "pass --policy DIR (scenario: controller.policy)"
        )
    from roboctl.learning.policy_controller import PolicyController  # needs the rl extra

    # Trained at one control period: a PeriodBound law, checked against its rate when the
    # setup is built (the CLI reads the period from the policy's folder).
    return BuiltController(PolicyController.load(context.policy, model=context.model), None)


def _hybrid(context: BuildContext) -> BuiltController:
    # The target force and the surface normal come with the task reference, tick by tick.
    gains = with_overrides(HybridGains.defaults(context.model), context.gains)
    controller = HybridForcePositionController(
        context.model, gains, control_period=context.control_period, axes=context.axes
    )
    return BuiltController(controller, gains)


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
            learns=True,
            default_trials=ILC_TRIALS,
        ),
        ControllerEntry("mpc", "model predictive control (iLQR, receding horizon)", _mpc),
        ControllerEntry(
            "policy",
            "a trained RL policy (--policy DIR; needs the rl extra)",
            _policy,
            needs_artifact=True,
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
    policy: str = "",
    task_axes: TaskAxes | None = None,
) -> BuiltController:
    """The controller called ``name`` for ``model``, default gains unless overridden.

    Args:
        name: Registry name (see ``CONTROLLERS``).
        model: The controller's model.
        control_period: Controller period [s].
        gains: Gain overrides by field name.
        friction: Friction law available for compensation.
        policy: Path of a trained policy for the ``policy`` law.
        task_axes: Task coordinates of a task-space law; ``None``: position only on arms
            with fewer than six joints, the full pose otherwise (:func:`default_task_axes`).

    Raises:
        UnknownName: For an unknown controller or gain name.
        InvalidGains: For a gain value the law rejects (a value of the wrong kind, too).
    """
    entry = controller_entry(name)
    if task_axes is not None:
        check_task_axes(task_axes)  # before the build: its TypeError is no gain problem
    context = BuildContext(model, control_period, dict(gains or {}), friction, policy, task_axes)
    try:
        return entry.build(context)
    except TypeError as e:
        # Only a gain override of the wrong kind (e.g. a string for a number) is the user's
        # gain problem; any other TypeError is a bug and keeps its traceback.
        if not context.gains:
            raise
        raise InvalidGains(", ".join(sorted(context.gains)), str(e)) from e


def gain_values(gains: object) -> dict[str, GainValue]:
    """The fields of a gain set as scenario values (numbers, per-joint lists, matrices as
    nested lists); fields that are not numeric (enums, flags) are left out."""
    if not dataclasses.is_dataclass(gains) or isinstance(gains, type):
        return {}
    values: dict[str, GainValue] = {}
    for f in dataclasses.fields(gains):
        if not f.init:
            continue
        value = getattr(gains, f.name)
        if isinstance(value, bool):
            continue
        if isinstance(value, int | float | np.floating | np.integer):
            values[f.name] = float(value)
        elif isinstance(value, np.ndarray) and value.dtype.kind in "fiu" and value.ndim <= 2:
            # A one-entry vector is a gain for every joint: written as the number it was.
            values[f.name] = (
                float(value[0]) if value.shape == (1,) else value.astype(float).tolist()
            )
    return values
