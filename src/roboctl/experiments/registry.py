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
from roboctl.experiments.law_catalog import LAWS, task_space_laws
from roboctl.models.friction import JointFriction
from roboctl.models.robot_model import RobotModel

GainSet = TypeVar("GainSet")
#: Natural frequency [rad/s] of the registry's PD + gravity gains (and of ILC's feedback).
PD_NATURAL_FREQUENCY = 20.0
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
        trust_policy_code: Let the ``policy`` law load a stable-baselines3 archive with
            stable-baselines3's own ``load()``, which unpickles (runs code from the file).
            Only a person at the command line or in Python may grant it, never a scenario.
    """

    model: RobotModel
    control_period: float = 1e-3
    gains: Mapping[str, GainValue] = {}
    friction: JointFriction | None = None
    policy: str = ""
    task_axes: TaskAxes | None = None
    trust_policy_code: bool = False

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
    """A registered controller: its :class:`~roboctl.experiments.law_catalog.LawInfo` (the
    fields of the same names, documented there) and its builder.

    Attributes:
        build: Builds the controller from a :class:`BuildContext`.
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
    for name, value in overrides.items():
        if name not in names:
            raise UnknownName(f"gain for {type(defaults).__name__}", name, names)
        _check_length(name, value, getattr(defaults, name))
    changes: dict[str, Any] = dict(overrides)
    return dataclasses.replace(defaults, **changes)


def _check_length(name: str, value: GainValue, default: Any) -> None:
    """InvalidGains naming ``name`` when a per-joint (or per-axis) override has neither one
    entry nor as many as the default: the gain set's own check would blame the field it
    compares against, which the user never touched."""
    if not isinstance(value, Sequence):
        return
    shape = np.shape(default)
    size = shape[0] if shape else 1
    if size > 1 and len(value) not in (1, size):
        raise InvalidGains(
            name, f"has {len(value)} entries; give one number or {size} (one per joint or axis)"
        )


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
        CartesianImpedanceGains.defaults(
            context.model, axes=axes, control_period=context.control_period
        ),
        context.gains,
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
            context.model,
            translational_stiffness=2e4,
            rotational_stiffness=1e3,
            axes=axes,
            control_period=context.control_period,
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
    # Imported here: the learning package is only needed when a policy runs.
    from roboctl.learning.policy_controller import PolicyController

    # Trained at one control period: a PeriodBound law, checked against its rate when the
    # setup is built (the CLI reads the period from the policy's folder). Loading refuses a
    # policy trained for another robot than the model, before the run.
    controller = PolicyController.load(
        context.policy, model=context.model, trust_policy_code=context.trust_policy_code
    )
    return BuiltController(controller, None)


def _hybrid(context: BuildContext) -> BuiltController:
    # The target force and the surface normal come with the task reference, tick by tick.
    gains = with_overrides(
        HybridGains.defaults(
            context.model, control_period=context.control_period, axes=context.axes
        ),
        context.gains,
    )
    controller = HybridForcePositionController(
        context.model, gains, control_period=context.control_period, axes=context.axes
    )
    return BuiltController(controller, gains)


#: Each law's builder, by registry name.
_BUILDERS: dict[str, Callable[[BuildContext], BuiltController]] = {
    "pid": _pid,
    "pd_gravity": _pd_gravity,
    "computed_torque": _computed_torque,
    "sliding_mode": _sliding_mode,
    "adaptive": _adaptive,
    "hinf": _hinf,
    "ilc": _ilc,
    "mpc": _mpc,
    "policy": _policy,
    "joint_impedance": _joint_impedance,
    "cartesian_impedance": _cartesian_impedance,
    "impedance": _impedance,
    "admittance": _admittance,
    "osc": _osc,
    "hybrid": _hybrid,
}
if set(_BUILDERS) != set(LAWS):  # one list of names, two halves: refuse to drift
    raise ImportError(
        f"laws without a builder or builders without a law: {set(_BUILDERS) ^ set(LAWS)}"
    )

CONTROLLERS: dict[str, ControllerEntry] = {
    name: ControllerEntry(build=_BUILDERS[name], **info._asdict()) for name, info in LAWS.items()
}


def task_space_controllers() -> tuple[str, ...]:
    """Names of the registered laws that track a tool reference."""
    return task_space_laws()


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
    trust_policy_code: bool = False,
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
        trust_policy_code: Let the ``policy`` law unpickle a stable-baselines3 archive
            (see :class:`BuildContext`).

    Raises:
        UnknownName: For an unknown controller or gain name.
        InvalidGains: For a gain value the law rejects (a value of the wrong kind, too).
    """
    entry = controller_entry(name)
    if task_axes is not None:
        check_task_axes(task_axes)  # before the build: its TypeError is no gain problem
    context = BuildContext(
        model, control_period, dict(gains or {}), friction, policy, task_axes, trust_policy_code
    )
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
