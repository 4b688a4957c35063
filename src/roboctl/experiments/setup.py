"""Setup: everything one run needs, built and validated in exactly one place.

A :class:`Setup` holds the robot model (what the controller believes), the plant (the robot as
it is: perturbations, friction, contact, sensors), the estimator, the reference (joint or task),
the controller, the rates and the duration. :func:`build_setup` makes one from a validated
:class:`~roboctl.experiments.scenario.Scenario`; Python users may construct one directly. Either
way construction wires the engine, so every requirement is checked before the first tick: the
controller's capabilities against what the plant, estimator and reference provide, its design
period against its rate, and the joints of every part.

Every entry point — ``roboctl run``/``compare``/``advise``/``sweep``/``rt``/``demo``, the
learning environments' plants and the Python API — gets its runs from here.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

import roboctl
from roboctl.controllers.controller import Controller
from roboctl.controllers.joint.ilc import LearnedFeedforwardController
from roboctl.controllers.joint.ilc_update import IterativeLearningUpdate
from roboctl.controllers.task_space.task_axes import TaskAxes, default_task_axes
from roboctl.errors import CapabilityMissing, InvalidGains, RoboctlError, UnknownName
from roboctl.estimators.estimator import Estimator
from roboctl.estimators.finite_difference import (
    FilteredDifferenceEstimator,
    FiniteDifferenceEstimator,
)
from roboctl.estimators.kalman import KalmanVelocityEstimator
from roboctl.experiments.registry import build_controller, gain_values
from roboctl.experiments.scenario import (
    JointTrajectoryKind,
    PlantKind,
    Scenario,
    ScenarioError,
    TaskAxesKind,
    TaskKind,
    VelocityEstimatorKind,
)
from roboctl.models.description import RobotDescription
from roboctl.models.friction import JointFriction
from roboctl.models.robot_model import Payload, RobotModel
from roboctl.plants.agreement import agreement
from roboctl.plants.contact import ContactSurface, table
from roboctl.plants.delayed_plant import DelayedPlant, DelayStart
from roboctl.plants.force_sensor import ForceTorqueSensor
from roboctl.plants.mujoco_model import CollisionGeometry
from roboctl.plants.mujoco_plant import MujocoPlant
from roboctl.plants.plant import SimulatedPlant
from roboctl.plants.rigid_body_plant import RigidBodyIntegrator, RigidBodyPlant
from roboctl.plants.sensors import JointSensors
from roboctl.runtime.executor import (
    ExecutorResult,
    MultiRateExecutor,
)
from roboctl.runtime.pacing import RealTimeOptions
from roboctl.runtime.run_log import RunLog
from roboctl.runtime.safety import SafetyController
from roboctl.runtime.safety_limits import SafetyLimits
from roboctl.runtime.simulate import control_loop, initial_position
from roboctl.runtime.trials import run_trials
from roboctl.trajectories.cartesian.cartesian_trajectory import CartesianTrajectory
from roboctl.trajectories.cartesian.circle import CircleTrajectory
from roboctl.trajectories.cartesian.line import LineTrajectory
from roboctl.trajectories.cartesian.quintic_scaling import QuinticScaling
from roboctl.trajectories.fourier import FourierTrajectory
from roboctl.trajectories.quintic import QuinticTrajectory
from roboctl.trajectories.setpoint import Setpoint
from roboctl.trajectories.sinusoid import SinusoidTrajectory
from roboctl.trajectories.spline import SplineTrajectory
from roboctl.trajectories.task_space import TaskSpaceTrajectory
from roboctl.trajectories.trajectory import Trajectory
from roboctl.trajectories.trapezoidal import TrapezoidalTrajectory
from roboctl.types import FloatArray

logger = logging.getLogger(__name__)

#: Size of the default joint move on every joint [rad] (signs alternate joint by joint).
DEFAULT_MOVE = 0.25
#: Distance kept from the joint limits by the default move [rad].
LIMIT_MARGIN = 0.1
#: Gap [m] between the tool and the table at the start of the press task.
PRESS_GAP = 5e-3
#: How far [m] the press task slides along the table.
PRESS_SLIDE = 0.2
#: Depth [m] below the table surface of the press task's pose reference: stiffness-based laws
#: (impedance) press by aiming below the surface; hybrid control regulates the force the
#: reference asks for along the normal and ignores the normal component of the pose.
PRESS_DEPTH = 5e-3
#: When the press task starts sliding [s] (after the approach and the force build-up).
PRESS_SLIDE_START = 1.5
#: Length [m] of the free-space line task and radius [m] of the circle task.
LINE_LENGTH, CIRCLE_RADIUS = 0.15, 0.05
#: Plant steps per control period on contact tasks: a stiff table wants a finer step.
CONTACT_SUBSTEPS = 4
#: Fastest motion-layer rate [Hz] in real time: the top of its typical band.
MOTION_RATE_MAX_HZ = 500.0
#: Share of a run with a joint's torque at its limit past which the run is reported as
#: saturated (a gain too high for the arm: the law is then a bang-bang one, not itself).
SATURATED_SHARE = 0.5
#: Smallest singular value of the home posture's task Jacobian relative to its largest (the
#: angular rows scaled by the tool's distance from the base, so that both are in metres)
#: below which the home is at a singularity for a task-space law: a stretched arm, or two
#: wrist axes in line (the UR files at q = 0).
SINGULAR_HOME_RATIO = 1e-2


class SetupResult(NamedTuple):
    """What running a setup produced.

    Attributes:
        log: The run log (the last trial's, for laws that learn over trials).
        trial_logs: Every trial's log for laws that learn over trials; empty otherwise.
        engine: The engine's result of the (last) run: timing statistics, real-time settings.
    """

    log: RunLog
    trial_logs: tuple[RunLog, ...]
    engine: ExecutorResult | None


@dataclass(frozen=True, kw_only=True, eq=False)
class Setup:
    """Everything one run needs (see the module docstring).

    Attributes:
        name: What the controller is called (its registry name, or any label).
        model: The controller's model of the robot.
        plant: The simulated robot (with its perturbations, friction, contact and sensors).
        trajectory: The reference: joint (a joint trajectory) or task (a TaskSpaceTrajectory).
        controller: The control law (behind a SafetyController unless the setup opted out).
        control_period: Servo period [s], a multiple of the plant step.
        duration: Length of the run [s], a whole number of control periods.
        estimator: Turns readings into the state the controller sees; ``None`` passes the
            readings through.
        motion_rate_hz: Rate of the motion layer that samples the reference [Hz]; ``None``
            samples it every servo tick (held, not interpolated). A slower rate hands the
            reference over by linear interpolation, sampled one motion period ahead.
        learning: The trial-to-trial update of a law that learns over repeated trials
            (iterative learning control: the controller is then a
            LearnedFeedforwardController); ``None`` otherwise.
        trials: Repetitions of the run for a learning law (≥ 1).
        gains: The gain set the controller uses, for writing the setup back to a scenario.
        q0: Start joint positions [rad]; the reference's at t = 0 by default.
        metadata: Entries copied into every run log's metadata.

    Raises:
        CapabilityMissing, DimensionMismatch, ValueError: From the engine's checks, at
            construction.
    """

    name: str
    model: RobotModel
    plant: SimulatedPlant
    trajectory: Trajectory
    controller: Controller
    control_period: float
    duration: float
    estimator: Estimator | None = None
    motion_rate_hz: float | None = None
    learning: IterativeLearningUpdate | None = None
    trials: int = 1
    gains: object | None = None
    q0: FloatArray | None = None
    metadata: Mapping[str, Any] = field(default_factory=dict)
    engine: MultiRateExecutor = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if isinstance(self.trials, bool) or not isinstance(self.trials, int) or self.trials < 1:
            raise ValueError(f"trials must be a positive integer, got {self.trials!r}")
        if self.trials > 1 and self.learning is None:
            raise ValueError(
                f"{self.name!r} does not learn over trials; trials = {self.trials} needs a law "
                "with a learning update (e.g. 'ilc')"
            )
        if self.learning is not None and _learner(self.controller) is None:
            raise ValueError(
                "a learning update needs a LearnedFeedforwardController (its feed-forward "
                f"table is what is learned), got {type(self.controller).__name__}"
            )
        engine = control_loop(
            self.plant,
            self.controller,
            self.trajectory,
            control_period=self.control_period,
            estimator=self.estimator,
            motion_rate_hz=self.motion_rate_hz,
        )
        engine.ticks(self.duration)  # a whole number of control periods, checked now
        object.__setattr__(self, "engine", engine)

    @property
    def start(self) -> FloatArray:
        """Start joint positions [rad]."""
        return initial_position(self.trajectory) if self.q0 is None else self.q0

    def run(
        self,
        *,
        real_time: RealTimeOptions | None = None,
        log_path: str | Path | None = None,
    ) -> SetupResult:
        """Run the setup (every trial, for a learning law) and return its log(s).

        Args:
            real_time: Pace by the wall clock with these options; ``None`` runs in simulated
                time, as fast as possible.
            log_path: Where to save the (last) run log as ``.npz``, if anywhere.
        """
        metadata = {"controller_name": self.name, **self.metadata}
        if self.learning is not None:
            if real_time is not None:
                raise ValueError(
                    f"{self.name!r} learns over repeated trials; run it in simulated time"
                )
            controller = _learner(self.controller)
            assert controller is not None  # checked at init
            trials = run_trials(
                self.engine,
                controller,
                self.learning,
                trials=self.trials,
                duration=self.duration,
                q0=self.start,
                metadata=metadata,
            )
            log = trials.logs[-1]
            result = SetupResult(log, trials.logs, None)
        else:
            outcome = self.engine.run(
                self.duration, q0=self.start, real_time=real_time, metadata=metadata
            )
            assert outcome.log is not None  # record_log defaults to True
            result = SetupResult(outcome.log, (), outcome)
        warning = saturation_warning(result.log, self.model, self.name)
        if warning is not None:
            logger.warning("%s", warning)
            result.log.metadata["torque_saturation_warning"] = warning
        if log_path is not None:
            result.log.save(log_path)
        return result

    def gain_values(self) -> dict[str, Any]:
        """The controller's gains as scenario values (``[controller.gains]``)."""
        return dict(gain_values(self.gains))


# ------------------------------------------------------------------------- the builder


def build_setup(
    scenario: Scenario,
    *,
    safety: bool | None = None,
    compute_deadline: float = math.inf,
    motion_rate_hz: float | None = None,
    trust_policy_code: bool = False,
) -> Setup:
    """The setup a validated scenario describes.

    Args:
        scenario: The scenario.
        safety: Put the controller behind a :class:`SafetyController` (as on a robot: a trip
            ends in the safe hold and then the brakes, never in a NaN); ``None`` (default):
            the scenario's ``safety`` (on unless the scenario opts out). Its limits are
            the robot's published ones, the F/T bounds the force sensor's rated range.
        compute_deadline: The law's compute budget per tick [s]: overrunning it
            ``overrun_ticks`` times in a row trips the safety layer (``inf``: not timed; real
            time passes the control period).
        motion_rate_hz: Rate of the motion layer [Hz] (see :attr:`Setup.motion_rate_hz`);
            ``None`` samples the reference every servo tick.
        trust_policy_code: Let stable-baselines3 unpickle a ``.zip`` policy archive (which
            runs any code it holds); never from a scenario file, only from its caller.

    Raises:
        ScenarioError: For a setting this robot or plant cannot honour (one line each).
    """
    s = scenario
    problems = s.problems()
    if problems:
        raise ScenarioError(problems)
    try:
        description = s.robot.description()
        model = description.build_model()
    except (RoboctlError, OSError) as e:
        raise ScenarioError([f"robot: {_first_line(e)}"]) from e
    task = s.reference.task if isinstance(s.reference.task, TaskKind) else None
    step = task is None and s.reference.trajectory is JointTrajectoryKind.STEP
    contact = task is TaskKind.PRESS
    environment: list[ContactSurface] = []
    trajectory: Trajectory
    try:
        if task is None:
            trajectory = joint_trajectory(s.reference.trajectory, model, s.duration)
        else:
            trajectory, environment = task_trajectory(
                task,
                model,
                s.duration,
                force_n=s.reference.force_n,
                stiffness=s.environment.stiffness_n_per_m,
                damping=s.environment.damping_n_s_per_m,
                friction=s.environment.friction,
            )
    except (RoboctlError, ValueError) as e:
        raise ScenarioError([f"reference: {_first_line(e)}"]) from e
    singular = None
    if task is not None:
        axes = _task_axes(s.controller.task_axes) or default_task_axes(model.dof)
        singular = singular_home_warning(model, axes, midpoint=description.home is None)
        if singular is not None:
            logger.warning("%s", singular)
    timestep = s.plant.timestep / CONTACT_SUBSTEPS if contact else s.plant.timestep
    # A force sensor on every task run of the realistic plant: the F/T laws need one.
    force_sensor = None
    if task is not None and s.plant.kind is PlantKind.MUJOCO:
        noise = s.sensors.ft_noise_n
        force_sensor = ForceTorqueSensor(
            force_noise_std=noise, torque_noise_std=noise / 10, seed=s.seed
        )
    sensors = s.sensors.joint_sensors(s.seed)
    try:
        plant = build_plant(
            description,
            model,
            kind=s.plant.kind,
            timestep=timestep,
            friction=description.friction if s.plant.friction else None,
            mass_scale=s.plant.mass_scale,
            payload_kg=s.plant.payload_kg,
            sensors=sensors,
            delay_ticks=s.plant.actuation_delay_ticks,
            environment=environment,
            force_sensor=force_sensor,
            collision=CollisionGeometry(s.robot.collision.value),
        )
    except (RoboctlError, ValueError) as e:
        raise ScenarioError([f"plant: {_first_line(e)}"]) from e
    try:
        built = build_controller(
            s.law,
            model,
            control_period=s.controller.control_period,
            gains=s.controller.gains,
            # Joint laws compensate the friction the plant simulates (none on a frictionless
            # plant); task-space laws run without compensation (their registry defaults).
            friction=description.friction if task is None and s.plant.friction else None,
            policy=s.controller.policy,
            task_axes=_task_axes(s.controller.task_axes),
            trust_policy_code=trust_policy_code,
        )
    except InvalidGains as e:
        raise ScenarioError([f"controller.gains.{e.field}: {_first_line(e)}"]) from e
    except UnknownName as e:
        raise ScenarioError([f"controller.gains: {_first_line(e)}"]) from e
    except (RoboctlError, ValueError, OSError, ImportError) as e:
        raise ScenarioError([f"controller: {_first_line(e)}"]) from e
    period = s.controller.control_period
    if safety is None:
        safety = s.safety
    controller = (
        _guarded(built.controller, model, period, force_sensor, compute_deadline)
        if safety
        else built.controller
    )
    try:
        return Setup(
            name=s.law,
            model=model,
            plant=plant,
            trajectory=trajectory,
            controller=controller,
            control_period=period,
            duration=s.duration,
            estimator=velocity_estimator(s.estimator.velocity, period, sensors),
            motion_rate_hz=motion_rate_hz,
            learning=built.learning,
            trials=s.controller.trials,
            gains=built.gains,
            # A step starts away from its reference; every other run where its reference does.
            q0=model.home.copy() if step else None,
            metadata={
                "robot": model.name,
                "task": task.value if task is not None else None,
                "trajectory": s.reference.trajectory.value if task is None else None,
                "seed": s.seed,
                # What a log reader needs to rebuild the run (replay, MCAP and rosbag2 metadata).
                "joint_names": list(model.joint_names),
                "tool_frame": model.tool_frame,
                "controller": s.law,
                "gains": gain_values(built.gains),
                "scenario": s.to_toml(),
                "roboctl_version": roboctl.__version__,
                "home_singularity_warning": singular,
            },
        )
    except CapabilityMissing as e:
        raise ScenarioError([f"controller.name: {_first_line(e)}"]) from e
    except (RoboctlError, ValueError) as e:
        raise ScenarioError([f"controller.control_period: {_first_line(e)}"]) from e


def _task_axes(kind: TaskAxesKind) -> TaskAxes | None:
    """The law's task coordinates; ``None`` lets the registry choose by the arm's joints."""
    return None if kind is TaskAxesKind.AUTO else TaskAxes(kind.value)


def _first_line(error: BaseException) -> str:
    lines = str(error).strip().splitlines()
    return lines[0] if lines else type(error).__name__


def _guarded(
    controller: Controller,
    model: RobotModel,
    period: float,
    force_sensor: ForceTorqueSensor | None,
    compute_deadline: float,
) -> SafetyController:
    """``controller`` behind the safety layer with the robot's limits and the sensor's rated
    F/T range (a law that learns over trials too: the trials drive the learner inside)."""
    try:
        limits = SafetyLimits.from_model(
            model,
            force_sensor=force_sensor,
            compute_deadline=compute_deadline,
            control_period=period,
        )
    except ValueError as e:
        raise ScenarioError([f"controller.control_period: {_first_line(e)}"]) from e
    return SafetyController(controller, model, limits, control_period=period)


def _learner(controller: Controller) -> LearnedFeedforwardController | None:
    """The law that learns over trials: the controller, or the one behind its safety layer."""
    inner = controller.inner if isinstance(controller, SafetyController) else controller
    return inner if isinstance(inner, LearnedFeedforwardController) else None


def saturation_warning(log: RunLog, model: RobotModel, name: str) -> str | None:
    """One line when a joint's applied torque sat at its limit for more than
    :data:`SATURATED_SHARE` of the run (``--gain kp=1e12``: the law is then bang-bang, and
    its tuning means nothing); ``None`` otherwise.

    Args:
        log: The run.
        model: The robot (its torque limits ``model.limits.torque_max`` [N·m]).
        name: The controller's name, for the message.
    """
    limit = model.limits.torque_max
    if log.steps == 0 or not np.isfinite(limit).any():
        return None
    # The plant clips to the limit exactly; a relative margin absorbs the rate limiter's sums.
    at_limit = np.abs(log.tau_applied) >= limit * (1.0 - 1e-9)
    share = at_limit.mean(axis=0)
    worst = int(np.argmax(share))
    if not share[worst] > SATURATED_SHARE:
        return None
    joints = ", ".join(
        f"{model.joint_names[j]} {100 * share[j]:.0f} %"
        for j in np.flatnonzero(share > SATURATED_SHARE)
    )
    return (
        f"{name}: torque at its limit for most of the run ({joints} of the ticks); the gains "
        "are too high for this robot's torque limits, lower them"
    )


def singular_home_warning(model: RobotModel, axes: TaskAxes, *, midpoint: bool) -> str | None:
    """One line when the home posture is at a singularity of the tool frame for a task on
    ``axes`` (see :data:`SINGULAR_HOME_RATIO`), where task-space laws cannot track; ``None``
    otherwise.

    Args:
        model: The robot, at its home posture ``model.home`` [rad].
        axes: The task coordinates the law controls.
        midpoint: Whether the home is the middle of the joint limits (none was given).
    """
    jacobian = model.frame_jacobian_world(model.home)[axes.rows].copy()
    if axes.has_orientation:
        reach = float(np.linalg.norm(model.frame_pose(model.home).translation))
        jacobian[3:] *= reach if reach > 1e-3 else 1.0
    singular_values = np.linalg.svd(jacobian, compute_uv=False)
    ratio = float(singular_values[-1] / singular_values[0]) if singular_values[0] > 0 else 0.0
    if ratio >= SINGULAR_HOME_RATIO:
        return None
    where = "the middle of the joint limits, as no home was given" if midpoint else "its home"
    return (
        f"{model.name}'s home posture ({where}) is at a singularity of its tool frame "
        f"{model.tool_frame!r} for a {axes.value} task (its Jacobian's smallest singular "
        f"value is {ratio:.1e} of the largest): task-space laws cannot track there; give a posture "
        "away from it with --set robot.home=[...] or [robot] home = [...]"
    )


def build_plant(
    description: RobotDescription,
    model: RobotModel,
    *,
    kind: PlantKind = PlantKind.MUJOCO,
    timestep: float = 1e-3,
    friction: JointFriction | None = None,
    mass_scale: float = 1.0,
    payload_kg: float = 0.0,
    sensors: JointSensors | None = None,
    delay_ticks: int = 0,
    delay_start: DelayStart = DelayStart.FIRST_COMMAND,
    environment: Sequence[ContactSurface] = (),
    force_sensor: ForceTorqueSensor | None = None,
    integrator: RigidBodyIntegrator = RigidBodyIntegrator.RK4,
    collision: CollisionGeometry = CollisionGeometry.NONE,
) -> SimulatedPlant:
    """The one plant builder: the robot as it really is, relative to the controller's model.

    Args:
        description: The robot (the controller's model is built from the same one).
        model: The controller's model (the rigid-body plant perturbs a copy of it).
        kind: MuJoCo (contact, sensors, integrator) or the exact rigid-body model.
        timestep: Integration step [s].
        friction: Joint friction the plant simulates; ``None`` for frictionless joints.
        mass_scale: Factor on every link's mass and inertia, unknown to the controller [-].
        payload_kg: Point mass at the tool, unknown to the controller [kg].
        sensors: Joint sensor model (ideal by default).
        delay_ticks: Control ticks between a command and its effect.
        delay_start: What the drives apply until the first command has come through.
        environment: Surfaces the tool can touch (MuJoCo only).
        force_sensor: A wrist F/T sensor (MuJoCo only).
        integrator: Integration scheme of the rigid-body plant.
        collision: Collision geometry of a MuJoCo plant generated from a URDF.

    Model and plant are checked to agree (``M`` and bias forces, before any perturbation);
    a disagreement is a :class:`~roboctl.errors.RobotFileWarning` naming the link and cause.

    Raises:
        ValueError: For a non-positive mass scale, a negative payload, or contact or force
            sensing asked of the rigid-body plant.
    """
    if not (math.isfinite(payload_kg) and payload_kg >= 0):
        raise ValueError(f"payload_kg must be a non-negative mass [kg], got {payload_kg}")
    if not (math.isfinite(mass_scale) and mass_scale > 0):
        raise ValueError(f"mass_scale must be a positive factor, got {mass_scale}")
    payload = Payload(mass=payload_kg) if payload_kg > 0 else None
    plant: SimulatedPlant
    if kind is PlantKind.MUJOCO:
        agreement(description)
        plant = MujocoPlant(
            description,
            collision=collision,
            timestep=timestep,
            friction=friction,
            sensors=sensors,
            mass_scale=mass_scale,
            payload=payload,
            environment=environment,
            force_sensor=force_sensor,
        )
    else:
        if environment or force_sensor is not None:
            raise ValueError(
                "the rigid-body plant has no contact and no force sensor; use kind = 'mujoco'"
            )
        truth = model
        if mass_scale != 1.0 or payload is not None:
            truth = model.perturbed(
                mass_scale=mass_scale, inertia_scale=mass_scale, payload=payload
            )
        plant = RigidBodyPlant(
            truth, timestep=timestep, friction=friction, sensors=sensors, integrator=integrator
        )
    if delay_ticks:
        return DelayedPlant(plant, delay_ticks, start=delay_start)
    return plant


def velocity_estimator(
    kind: VelocityEstimatorKind, control_period: float, sensors: JointSensors
) -> Estimator | None:
    """The joint-velocity estimator of that kind, tuned to the encoder model."""
    if kind is VelocityEstimatorKind.NONE:
        return None
    if kind is VelocityEstimatorKind.FINITE_DIFFERENCE:
        return FiniteDifferenceEstimator(control_period)
    if kind is VelocityEstimatorKind.BUTTERWORTH:
        return FilteredDifferenceEstimator(control_period)
    quantum = sensors.encoder_resolution
    # σ² = Δ²/12 + σ_n²; a floor keeps the Riccati equation well posed for ideal encoders.
    sigma = max(math.sqrt(quantum**2 / 12 + sensors.position_noise_std**2), 1e-7)
    return KalmanVelocityEstimator(control_period, measurement_noise_std=sigma)


def joint_target(model: RobotModel) -> FloatArray:
    """The pose [rad] the default joint move goes to: ``home ± DEFAULT_MOVE`` (signs
    alternating joint by joint), kept ``LIMIT_MARGIN`` inside the limits."""
    signs = np.where(np.arange(model.dof) % 2 == 0, 1.0, -1.0)
    lo = model.limits.position_min + LIMIT_MARGIN
    hi = model.limits.position_max - LIMIT_MARGIN
    return np.clip(model.home + signs * DEFAULT_MOVE, lo, hi)


def joint_trajectory(kind: JointTrajectoryKind, model: RobotModel, duration: float) -> Trajectory:
    """The joint reference of that kind from the robot's home pose toward
    :func:`joint_target`, moving in the first half of ``duration`` [s], then holding (the
    periodic ones, sine and Fourier, span the whole run)."""
    home, target, half = model.home, joint_target(model), duration / 2
    limits = model.limits
    delta = target - home
    if kind is JointTrajectoryKind.STEP:
        return Setpoint(target)  # the setup starts the arm at home: a step of `delta`
    if kind is JointTrajectoryKind.QUINTIC:
        return QuinticTrajectory(home, target, half, limits=limits)
    if kind is JointTrajectoryKind.TRAPEZOID:
        # LSPB over `half` with a blend of a third of it: v = 1.5 D/T, a = 4.5 D/T².
        distance = max(float(np.abs(delta).max()), 1e-9)
        return TrapezoidalTrajectory(
            home, target, 1.5 * distance / half, 4.5 * distance / half**2, limits=limits
        )
    if kind is JointTrajectoryKind.SPLINE:
        lo = limits.position_min + LIMIT_MARGIN
        hi = limits.position_max - LIMIT_MARGIN
        via = [np.clip(home + f * delta, lo, hi) for f in (0.6, 1.3)]
        times = [0.0, half / 3, 2 * half / 3, half]
        return SplineTrajectory(np.array(times), np.array([home, *via, target]), limits=limits)
    if kind is JointTrajectoryKind.SINE:
        return SinusoidTrajectory(
            home + delta / 2, delta / 2, 1.0 / duration, -np.pi / 2, limits=limits
        )
    gentle = dataclasses.replace(
        limits,
        velocity_max=0.5 * np.minimum(limits.velocity_max, 2.0),
        acceleration_max=0.5 * np.minimum(limits.acceleration_max, 4.0),
    )
    return FourierTrajectory.random_within_limits(
        gentle, harmonics=5, base_frequency=1.0 / duration, seed=0, q0=home
    )


def task_trajectory(
    task: TaskKind,
    model: RobotModel,
    duration: float,
    *,
    force_n: float = 10.0,
    stiffness: float = 5e4,
    damping: float = 200.0,
    friction: float = 0.3,
) -> tuple[TaskSpaceTrajectory, list[ContactSurface]]:
    """The tool reference of a task from the robot's home pose, and the surfaces it touches.

    * ``LINE``: a 15 cm straight line along world y in the first half of ``duration``, then a
      hold; orientation fixed.
    * ``CIRCLE``: one turn of a 5 cm circle in the horizontal plane through the tool.
    * ``PRESS``: a table 5 mm below the tool; approach, press with ``force_n`` [N] (the
      reference's desired wrench, along the table's normal), slide 20 cm along y from 1.5 s
      over half the remaining time, hold.
    """
    start = model.frame_pose(model.home)
    cartesian: CartesianTrajectory
    if task is TaskKind.PRESS:
        surface_height = start.translation[2] - PRESS_GAP
        surface = table(
            height=surface_height, stiffness=stiffness, damping=damping, friction=friction
        )
        start = pin.SE3(
            start.rotation, np.array([*start.translation[:2], surface_height - PRESS_DEPTH])
        )
        slide = pin.SE3(start.rotation, start.translation + np.array([0.0, PRESS_SLIDE, 0.0]))
        motion_time = max((duration - PRESS_SLIDE_START) / 2, 0.1)
        cartesian = LineTrajectory(
            start, slide, QuinticScaling(motion_time), t_start=PRESS_SLIDE_START
        )
        normal = surface.normal
        wrench = np.concatenate([force_n * normal, np.zeros(3)])
        return TaskSpaceTrajectory(cartesian, model.home, wrench=wrench, normal=normal), [surface]
    if task is TaskKind.LINE:
        goal = pin.SE3(start.rotation, start.translation + np.array([0.0, LINE_LENGTH, 0.0]))
        cartesian = LineTrajectory(start, goal, QuinticScaling(duration / 2))
    else:
        center = start.translation - np.array([CIRCLE_RADIUS, 0.0, 0.0])
        cartesian = CircleTrajectory(
            center, np.array([0.0, 0.0, 1.0]), CIRCLE_RADIUS, 0.0, 2 * math.pi,
            QuinticScaling(duration * 0.8), rotation=start.rotation,
        )  # fmt: skip
    return TaskSpaceTrajectory(cartesian, model.home), []
