"""MultiRateExecutor: planning, motion, force and joint-servo layers, each at its own rate,
driving one plant, in simulated time or in wall-clock real time with deadline statistics.

**Schedule.** The base tick runs at the fastest layer's rate, which must be the servo's; every
other rate must divide it into a whole number of base ticks (``base / rate`` an integer), else
construction fails with a ValueError listing rates that work. Layer ``i`` with divisor
``d_i = base / rate_i`` is released at base ticks ``k = 0, d_i, 2 d_i, …``; at time
``t_k = k / base_rate`` [s] in simulated time, and at wall-clock deadline
``start + t_k`` in real time.

**Order within a tick.** Layers that are due run slower first, in :class:`LayerRole` order —
planning → motion → force → servo — so a faster layer always sees the output its slower
neighbour produced in the same tick. Then the servo layer's :class:`TorqueCommand` is held on
the plant for one base period (``plant.step(tau, substeps)``).

**Hand-over.** Each layer receives, besides the robot state, the output of the next slower
layer present (its *upstream*), handed over as the layer's :class:`Handover` says:

* ``ZERO_ORDER_HOLD``: the upstream's latest output ``y_j`` (produced at ``T_j ≤ t``);
* ``LINEAR``: ``y_{j−1} + s (y_j − y_{j−1})`` with ``s = (t − T_j) · rate_up ∈ [0, 1)`` —
  a ramp from the previous output to the latest over one upstream period. Interpolating
  without predicting costs one upstream period of lag; a :class:`TrajectoryLayer` with
  ``lead_s`` equal to its period cancels it (then the ramp passes through the trajectory's
  samples exactly). Before the upstream's second output, the first is held.

**Real time and overruns.** With :class:`RealTimeOptions`, the executor waits for each tick's
deadline with the chosen :class:`PacingStrategy`. When a tick ends after the next tick's
deadline, the executor *skips* every tick whose deadline has passed rather than running them
late to catch up, counts them as deadline misses, and holds the last torque on the plant over
the skipped ticks (what a robot's drive does when no new command arrives). A slower layer
whose release fell in the skipped ticks runs once at the next tick that is executed.

``simulate(plant, controller, trajectory)`` is the special case of one :class:`TrajectoryLayer`
(motion) and one :class:`ControllerLayer` (servo) at the control rate, in simulated time.
"""

from __future__ import annotations

import enum
import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol, cast, runtime_checkable

import numpy as np
import pinocchio as pin

from roboctl._validation import ArrayLike
from roboctl.controllers.controller import Capability, Controller
from roboctl.errors import DimensionMismatch, RoboctlError
from roboctl.estimators.estimator import Estimator
from roboctl.runtime.pacing import (
    AppliedRealTime,
    Pacer,
    PacingStrategy,
    RealTimeOptions,
    real_time_process,
)
from roboctl.runtime.run_log import RunLog
from roboctl.runtime.simulate import substeps_per_tick
from roboctl.runtime.timing import TimingRecorder, TimingStatistics
from roboctl.trajectories.trajectory import Trajectory
from roboctl.types import (
    CartesianReference,
    FloatArray,
    Reference,
    RobotState,
    SensorReading,
    TorqueCommand,
)

logger = logging.getLogger(__name__)

#: Relative tolerance when checking that a rate divides the base rate, or a duration spans a
#: whole number of base ticks.
_RATIO_TOLERANCE = 1e-9


class LayerRole(enum.IntEnum):
    """Which layer of the control stack a layer is; the order is the order within a tick."""

    PLANNING = 0
    """Task or motion planning, typically 1–50 Hz."""
    MOTION = 1
    """Trajectory generation / interpolation, typically 100–500 Hz."""
    FORCE = 2
    """Force or impedance shaping of the reference, typically 0.5–1 kHz."""
    SERVO = 3
    """Joint servo producing the torque sent to the plant, typically 1–10 kHz."""


#: Typical rate ranges [Hz] of each role (documentation and error messages; not enforced).
TYPICAL_RATES_HZ: dict[LayerRole, tuple[float, float]] = {
    LayerRole.PLANNING: (1.0, 50.0),
    LayerRole.MOTION: (100.0, 500.0),
    LayerRole.FORCE: (500.0, 1000.0),
    LayerRole.SERVO: (1000.0, 10000.0),
}


class Handover(enum.Enum):
    """How a layer receives the output of its slower upstream layer between the latter's
    updates (see the module docstring)."""

    ZERO_ORDER_HOLD = "zero_order_hold"
    """The upstream's latest output, held until the next one."""
    LINEAR = "linear"
    """A ramp from the upstream's previous output to its latest, over one upstream period."""


class LayerInputs(NamedTuple):
    """What a layer gets on each update.

    Attributes:
        state: The robot state at this tick (the estimator's output, or the sensor readings).
        upstream: The next slower layer's output, handed over per the layer's
            :class:`Handover`; ``None`` for the slowest layer.
    """

    state: RobotState
    upstream: Any


@runtime_checkable
class Layer(Protocol):
    """One layer of the control stack, updated at its own rate.

    ``reset`` is called once before the first tick of a run; ``update`` once per release of
    the layer. The servo layer's ``update`` returns a :class:`TorqueCommand`; other layers
    return whatever their downstream layer expects (a :class:`Reference` for a controller).
    Linear hand-over needs outputs that can be interpolated: a Reference, a TorqueCommand, a
    float array or a float.
    """

    def reset(self, state: RobotState) -> None:
        """Clear internal memory before a run starting at ``state``."""
        ...

    def update(self, t: float, inputs: LayerInputs) -> Any:
        """The layer's output at time ``t`` [s]."""
        ...


class TorqueDriven(Protocol):
    """What the executor drives: anything that takes joint torques and returns sensor
    readings — a :class:`~roboctl.plants.plant.Plant`, or a link to a real robot.

    ``ground_truth()`` and ``tool_wrench()``, where present, fill the log's true-state and
    wrench series (NaN without them); ``measures_wrench`` (default False) says whether
    readings carry a wrench.
    """

    @property
    def dof(self) -> int:
        """Number of actuated joints."""
        ...

    @property
    def timestep(self) -> float:
        """Step [s] of ``step``; a base tick spans an integer number of them."""
        ...

    def reset(self, q: ArrayLike, v: ArrayLike | None = None) -> SensorReading:
        """Start at joint positions ``q`` [rad], velocities ``v`` [rad/s]; first reading."""
        ...

    def step(self, tau: ArrayLike, substeps: int = 1) -> SensorReading:
        """Apply joint torques ``tau`` [N·m] for ``substeps`` steps, then read the sensors."""
        ...


@dataclass(frozen=True)
class ScheduledLayer:
    """A layer with its role, rate and the way it receives its upstream's output.

    Attributes:
        role: Which layer of the stack it is (sets the order within a tick).
        layer: The layer.
        rate_hz: Update rate [Hz]; must divide the servo rate into whole base ticks.
        handover: How this layer receives its upstream's output.
    """

    role: LayerRole
    layer: Layer
    rate_hz: float
    handover: Handover = Handover.ZERO_ORDER_HOLD

    def __post_init__(self) -> None:
        if not isinstance(self.role, LayerRole):
            raise TypeError(
                f"role must be a LayerRole ({', '.join(r.name for r in LayerRole)}), "
                f"got {self.role!r}"
            )
        if not isinstance(self.handover, Handover):
            raise TypeError(
                f"handover must be a Handover ({', '.join(h.name for h in Handover)}), "
                f"got {self.handover!r}"
            )
        rate = self.rate_hz
        if isinstance(rate, bool) or not (isinstance(rate, int | float) and rate > 0):
            raise ValueError(
                f"{self.role.name.lower()} rate_hz must be a positive number, got {rate!r}"
            )
        if not math.isfinite(rate):
            raise ValueError(f"{self.role.name.lower()} rate_hz must be finite, got {rate!r}")

    @property
    def name(self) -> str:
        """The role's name in lower case (``planning``, ``motion``, ``force``, ``servo``)."""
        return self.role.name.lower()


class TrajectoryLayer:
    """A :class:`~roboctl.trajectories.trajectory.Trajectory` as a motion layer: outputs
    ``trajectory.sample(t + lead_s)``.

    Args:
        trajectory: The joint reference.
        lead_s: How far ahead to sample [s]; set it to the layer's period under
            ``Handover.LINEAR`` downstream to cancel the interpolation's one-period lag.
    """

    def __init__(self, trajectory: Trajectory, *, lead_s: float = 0.0) -> None:
        if not (math.isfinite(lead_s) and lead_s >= 0):
            raise ValueError(f"lead_s must be a non-negative number of seconds, got {lead_s}")
        self.trajectory = trajectory
        self.lead_s = float(lead_s)

    @property
    def dof(self) -> int:
        """Number of joints of the trajectory."""
        return self.trajectory.dof

    def reset(self, state: RobotState) -> None:
        """Nothing to clear: a trajectory is a function of time."""

    def update(self, t: float, inputs: LayerInputs) -> Reference:
        """The reference at ``t + lead_s`` [s]; the inputs are not used."""
        return self.trajectory.sample(t + self.lead_s)


class ControllerLayer:
    """A :class:`~roboctl.controllers.controller.Controller` as the servo (or force) layer:
    ``controller.compute(state, upstream)`` with the upstream's :class:`Reference`.

    The measured wrench reaches the controller only if it declares ``FT_SENSOR`` (as in
    :func:`~roboctl.runtime.simulate`).

    Args:
        controller: The control law.
    """

    def __init__(self, controller: Controller) -> None:
        self.controller = controller
        self.requires = controller.requires
        self._pass_wrench = bool(controller.requires & Capability.FT_SENSOR)

    @property
    def dof(self) -> int:
        """Number of joints the controller commands."""
        return self.controller.dof

    def reset(self, state: RobotState) -> None:
        """Reset the controller (clears its memory, checks the state's dimensions)."""
        self.controller.reset(self._visible(state))

    def update(self, t: float, inputs: LayerInputs) -> TorqueCommand:
        """Joint torques [N·m] for the state and the upstream reference."""
        return self.controller.compute(
            self._visible(inputs.state), cast(Reference, inputs.upstream)
        )

    def _visible(self, state: RobotState) -> RobotState:
        if state.wrench is not None and not self._pass_wrench:
            return RobotState(t=state.t, q=state.q, v=state.v)
        return state


class ExecutorResult(NamedTuple):
    """What a run of the :class:`MultiRateExecutor` returns.

    Attributes:
        timing: Timing statistics per layer and per base tick.
        log: One row per executed base tick (``None`` if the run did not record one).
        applied: The real-time process settings the OS granted; ``None`` in simulated time.
    """

    timing: TimingStatistics
    log: RunLog | None
    applied: AppliedRealTime | None

    def to_dict(self) -> dict[str, object]:
        """The timing statistics as a JSON-ready dictionary (see
        :meth:`TimingStatistics.to_dict`), plus the applied real-time settings."""
        result = self.timing.to_dict()
        applied = self.applied
        result["fifo_priority"] = None if applied is None else applied.fifo_priority
        result["cpu_affinity"] = (
            None if applied is None or applied.cpu_affinity is None else list(applied.cpu_affinity)
        )
        result["gc_paused"] = False if applied is None else applied.gc_paused
        return result


class MultiRateExecutor:
    """Runs layers at their own rates on one plant (see the module docstring for the schedule,
    the order within a tick, the hand-over and the handling of overruns).

    Args:
        plant: What takes the torques: a plant, or a link to a robot (:class:`TorqueDriven`).
        layers: The layers, any order (they run in :class:`LayerRole` order); exactly one
            per role used, a SERVO layer required, rates non-decreasing from planning to
            servo, each dividing the servo rate.
        estimator: Turns sensor readings into the state the layers see, once per base
            tick; ``None`` hands them the readings.
        clock_ns: Monotonic clock [ns] for pacing and compute times; a test may inject one.

    Raises:
        ValueError: For a rate that does not divide the servo rate (the rates that do are
            listed), a base period that is not a multiple of ``plant.timestep``, a missing
            servo layer or a repeated role.
        DimensionMismatch: For a layer with a ``dof`` other than the plant's.
        RoboctlError: For a layer that requires a capability the plant does not provide.
    """

    def __init__(
        self,
        plant: TorqueDriven,
        layers: Sequence[ScheduledLayer],
        *,
        estimator: Estimator | None = None,
        clock_ns: Callable[[], int] = time.perf_counter_ns,
    ) -> None:
        ordered = sorted(layers, key=lambda s: s.role)
        roles = [s.role for s in ordered]
        if len(set(roles)) != len(roles):
            raise ValueError(
                f"each role may appear once, got {[r.name for r in roles]}; combine layers of "
                "the same role into one"
            )
        if not ordered or ordered[-1].role is not LayerRole.SERVO:
            raise ValueError(
                "a SERVO layer is required: it produces the torque sent to the plant (wrap a "
                "controller in ControllerLayer)"
            )
        base = float(ordered[-1].rate_hz)
        divisors = []
        for scheduled in ordered:
            divisors.append(_divisor(scheduled, base))
        self.plant = plant
        self.layers: tuple[ScheduledLayer, ...] = tuple(ordered)
        self.estimator = estimator
        self.clock_ns = clock_ns
        self.base_rate_hz = base
        self.divisors: tuple[int, ...] = tuple(divisors)
        self.substeps = substeps_per_tick(1.0 / base, plant.timestep)
        provided = Capability.MODEL
        if getattr(plant, "measures_wrench", False):
            provided |= Capability.FT_SENSOR
        if estimator is not None and getattr(estimator, "observer", None) is not None:
            provided |= Capability.FT_SENSOR  # an estimated wrench fills RobotState.wrench
        for scheduled in ordered:
            dof = getattr(scheduled.layer, "dof", None)
            if dof is not None and dof != plant.dof:
                raise DimensionMismatch(f"{scheduled.name} layer joints", (plant.dof,), (dof,))
            requires = getattr(scheduled.layer, "requires", Capability.NONE)
            missing = requires & ~provided
            if missing:
                raise RoboctlError(
                    f"the {scheduled.name} layer requires {missing}, which this setup does "
                    "not provide; configure a force/torque sensor or pick another controller"
                )

    def ticks(self, duration: float) -> int:
        """Base ticks in ``duration`` [s]; ValueError unless it is a whole, positive number."""
        if not (isinstance(duration, int | float) and math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
        exact = duration * self.base_rate_hz
        ticks = round(exact)
        if ticks < 1 or abs(exact - ticks) > _RATIO_TOLERANCE * max(exact, 1.0):
            raise ValueError(
                f"duration {duration} s is not a whole number of {self.base_rate_hz:g} Hz base "
                f"ticks; choose e.g. {max(ticks, 1) / self.base_rate_hz:g} s"
            )
        return ticks

    def run(
        self,
        duration: float,
        *,
        q0: ArrayLike,
        v0: ArrayLike | None = None,
        real_time: RealTimeOptions | None = None,
        record_log: bool = True,
        metadata: dict[str, Any] | None = None,
    ) -> ExecutorResult:
        """Run for ``duration`` [s] from ``(q0, v0)``.

        Args:
            duration: Time to cover [s], a whole number of base ticks.
            q0: Initial joint positions [rad].
            v0: Initial joint velocities [rad/s]; zero by default.
            real_time: Pace by the wall clock with these options; ``None`` runs in simulated
                time, as fast as possible.
            record_log: Record a :class:`RunLog` (one row per executed base tick).
            metadata: Extra entries for the log's metadata.

        Returns:
            Timing statistics, the log, and the real-time settings that were applied.
        """
        ticks = self.ticks(duration)
        if real_time is None:
            return self._run(ticks, q0, v0, None, None, record_log, metadata)
        with real_time_process(real_time) as applied:
            return self._run(ticks, q0, v0, real_time, applied, record_log, metadata)

    def _run(
        self,
        ticks: int,
        q0: ArrayLike,
        v0: ArrayLike | None,
        options: RealTimeOptions | None,
        applied: AppliedRealTime | None,
        record_log: bool,
        metadata: dict[str, Any] | None,
    ) -> ExecutorResult:
        plant, estimator, clock = self.plant, self.estimator, self.clock_ns
        layers = [s.layer for s in self.layers]
        handovers = [s.handover for s in self.layers]
        rates = [float(s.rate_hz) for s in self.layers]
        divisors = self.divisors
        count = len(layers)
        base = self.base_rate_hz
        substeps = self.substeps
        real_time = options is not None
        pacer = Pacer(options.pacing, clock_ns=clock) if options is not None else None

        recorders = [
            TimingRecorder(s.name, s.rate_hz, (ticks - 1) // d + 1)
            for s, d in zip(self.layers, divisors, strict=True)
        ]
        tick_recorder = TimingRecorder("tick", base, ticks)
        log = _LogRecorder(plant, ticks) if record_log else None

        reading = plant.reset(q0, v0)
        state = _measured(reading) if estimator is None else estimator.reset(reading)
        for layer in layers:
            layer.reset(state)

        # Hand-over memory: the latest and previous output of each layer, and when it came.
        latest: list[Any] = [None] * count
        previous: list[Any] = [None] * count
        produced_at = [0.0] * count
        last_release = [-1] * count
        period_ns = 1e9 / base
        layer_period_ns = [1e9 / r for r in rates]

        wall_start = clock()
        # The first deadline one period ahead, so that setting up does not make tick 0 late.
        t0 = wall_start + round(period_ns) if real_time else wall_start
        k = 0
        while k < ticks:
            if pacer is not None:
                wake = pacer.wait_until(t0 + round(k * period_ns))
                tick_deadline = t0 + round((k + 1) * period_ns)
            else:
                wake = clock()
                tick_deadline = wake + round(period_ns)
            t = k / base
            if k > 0:
                state = _measured(reading) if estimator is None else estimator.update(reading)
            upstream: Any = None
            output: Any = None
            servo_upstream: Any = None
            for i in range(count):
                release = k // divisors[i]
                if release != last_release[i]:
                    last_release[i] = release
                    start = clock()
                    output = layers[i].update(t, LayerInputs(state, upstream))
                    end = clock()
                    if real_time:
                        deadline = t0 + round((release + 1) * divisors[i] * period_ns)
                    else:
                        deadline = start + round(layer_period_ns[i])
                    recorders[i].record(start, end, deadline)
                    previous[i] = latest[i] if latest[i] is not None else output
                    latest[i] = output
                    produced_at[i] = t
                else:
                    output = latest[i]
                if i + 1 < count:
                    upstream = _handed_over(
                        handovers[i + 1], previous[i], latest[i], produced_at[i], rates[i], t
                    )
                    if i + 1 == count - 1:
                        servo_upstream = upstream
            if not isinstance(output, TorqueCommand):
                raise TypeError(
                    f"the servo layer returned {type(output).__name__}, not a TorqueCommand; "
                    "the servo layer must produce the torque sent to the plant"
                )
            command = output
            if log is not None:
                log.record(t, reading, state, servo_upstream, command)
            reading = plant.step(command.tau, substeps)
            if log is not None:
                log.applied(reading)
            end = clock()
            tick_recorder.record(wake, end, tick_deadline)
            next_k = k + 1
            if real_time and end > tick_deadline:
                # Overrun: skip every tick whose deadline has passed instead of running them
                # late; the drive holds the last torque over them.
                while next_k < ticks and t0 + round(next_k * period_ns) < end:
                    next_k += 1
                held = next_k - k - 1
                if held:
                    reading = plant.step(command.tau, substeps * held)
            k = next_k
        wall_time = (clock() - wall_start) * 1e-9

        layer_timing = tuple(
            recorder.summary(scheduled=(ticks - 1) // d + 1, real_time=real_time)
            for recorder, d in zip(recorders, divisors, strict=True)
        )
        duration = ticks / base
        timing = TimingStatistics(
            real_time=real_time,
            pacing=None if options is None else options.pacing.name,
            base_rate_hz=base,
            duration_s=duration,
            wall_time_s=wall_time,
            overall=tick_recorder.summary(scheduled=ticks, real_time=real_time),
            layers=layer_timing,
        )
        run_log = None
        if log is not None:
            info: dict[str, Any] = {
                "controller": _controller_name(layers[-1]),
                "plant": type(plant).__name__,
                "estimator": None if estimator is None else type(estimator).__name__,
                "control_period": 1.0 / base,
                "plant_timestep": plant.timestep,
                "duration": duration,
                "wall_time": wall_time,
                "realtime_factor": duration / wall_time if wall_time > 0 else float("inf"),
                "layers": {s.name: s.rate_hz for s in self.layers},
                "real_time": real_time,
            }
            info.update(metadata or {})
            compute_s: FloatArray = (
                recorders[-1].compute_ns.astype(float) * 1e-9
            )  # the servo runs every executed tick
            run_log = log.finish(info, self.layers[-1].layer, compute_s)
        return ExecutorResult(timing=timing, log=run_log, applied=applied)


def _divisor(scheduled: ScheduledLayer, base: float) -> int:
    rate = float(scheduled.rate_hz)
    ratio = base / rate
    divisor = round(ratio)
    if divisor >= 1 and abs(ratio - divisor) <= _RATIO_TOLERANCE * ratio:
        return divisor
    low, high = TYPICAL_RATES_HZ[scheduled.role]
    candidates = [base / n for n in range(1, 10_001) if low <= base / n <= high][:10]
    if not candidates:
        candidates = [base / n for n in range(1, 9)]
    if rate > base:
        reason = f"is faster than the {base:g} Hz servo rate (layers run slower first)"
    else:
        reason = f"does not divide the {base:g} Hz servo rate into whole base ticks"
    raise ValueError(
        f"{scheduled.name} rate {rate:g} Hz {reason}; rates that work for {scheduled.name}: "
        f"{', '.join(f'{c:.6g}' for c in candidates)} Hz (servo rate / n)"
    )


def _measured(reading: SensorReading) -> RobotState:
    return RobotState(t=reading.t, q=reading.q, v=reading.v, wrench=reading.wrench)


def _handed_over(
    handover: Handover, previous: Any, latest: Any, produced_at: float, rate: float, t: float
) -> Any:
    if handover is Handover.ZERO_ORDER_HOLD:
        return latest
    s = (t - produced_at) * rate
    if s <= 0.0:
        return previous
    if s >= 1.0:  # the upstream missed a release (overrun): hold its latest output
        return latest
    return _interpolate(previous, latest, s)


def _interpolate(a: Any, b: Any, s: float) -> Any:
    """``a + s (b − a)`` for the outputs linear hand-over supports."""
    if a is b:
        return a
    if isinstance(a, Reference):
        return Reference(
            t=a.t + s * (b.t - a.t),
            q=a.q + s * (b.q - a.q),
            v=a.v + s * (b.v - a.v),
            a=a.a + s * (b.a - a.a),
            task=_interpolate_task(a.task, b.task, s),
        )
    if isinstance(a, TorqueCommand):
        return TorqueCommand(tau=a.tau + s * (b.tau - a.tau))
    if isinstance(a, np.ndarray | float):
        return a + s * (b - a)
    raise TypeError(
        f"linear hand-over cannot interpolate {type(a).__name__}; output a Reference, a "
        "TorqueCommand, a float array or a float, or use Handover.ZERO_ORDER_HOLD"
    )


def _interpolate_task(
    a: CartesianReference | None, b: CartesianReference | None, s: float
) -> CartesianReference | None:
    if a is None or b is None:
        return a
    # Position and orientation apart (a straight line and a slerp), as the Cartesian
    # trajectories are built, rather than along the SE(3) screw, which bends the path.
    rotation_a = a.pose.rotation
    rotation = rotation_a @ pin.exp3(s * pin.log3(rotation_a.T @ b.pose.rotation))
    translation = a.pose.translation + s * (b.pose.translation - a.pose.translation)
    return CartesianReference(
        t=a.t + s * (b.t - a.t),
        pose=pin.SE3(rotation, translation),
        twist=a.twist + s * (b.twist - a.twist),
        acceleration=a.acceleration + s * (b.acceleration - a.acceleration),
    )


def _controller_name(layer: Layer) -> str:
    if isinstance(layer, ControllerLayer):
        return type(layer.controller).__name__
    return type(layer).__name__


class _LogRecorder:
    """Preallocated RunLog series, filled one executed base tick at a time."""

    def __init__(self, plant: TorqueDriven, ticks: int) -> None:
        n = plant.dof
        self._truth: Callable[[], RobotState] | None = getattr(plant, "ground_truth", None)
        self._wrench: Callable[[], FloatArray] | None = getattr(plant, "tool_wrench", None)
        joint = (
            "q", "v", "q_measured", "v_measured", "q_estimated", "v_estimated", "q_ref",
            "v_ref", "a_ref", "tau", "tau_applied",
        )  # fmt: skip
        self.series: dict[str, FloatArray] = {name: np.full((ticks, n), np.nan) for name in joint}
        for name, width in (
            ("task_position_ref", 3), ("task_rotation_ref", 9), ("wrench", 6),
            ("wrench_measured", 6),
        ):  # fmt: skip
            self.series[name] = np.full((ticks, width), np.nan)
        self.t = np.empty(ticks)
        self.row = 0

    def record(
        self,
        t: float,
        reading: SensorReading,
        state: RobotState,
        reference: Any,
        command: TorqueCommand,
    ) -> None:
        """The row of the tick at ``t``, before the plant steps."""
        k, series = self.row, self.series
        self.t[k] = t
        if self._truth is not None:
            truth = self._truth()
            series["q"][k] = truth.q
            series["v"][k] = truth.v
        series["q_measured"][k] = reading.q
        series["v_measured"][k] = reading.v
        series["q_estimated"][k] = state.q
        series["v_estimated"][k] = state.v
        if isinstance(reference, Reference):
            series["q_ref"][k] = reference.q
            series["v_ref"][k] = reference.v
            series["a_ref"][k] = reference.a
            task = reference.task
            if task is not None:
                series["task_position_ref"][k] = task.pose.translation
                series["task_rotation_ref"][k] = task.pose.rotation.ravel()
        series["tau"][k] = command.tau
        if reading.wrench is not None:
            series["wrench_measured"][k] = reading.wrench
        if self._wrench is not None:
            series["wrench"][k] = self._wrench()

    def applied(self, reading: SensorReading) -> None:
        """The torque the plant applied over the tick just recorded; ends the row."""
        self.series["tau_applied"][self.row] = reading.tau_applied
        self.row += 1

    def finish(self, metadata: dict[str, Any], servo: Layer, compute_s: FloatArray) -> RunLog:
        """The log of the executed ticks, with the servo layer's compute times [s]."""
        rows = self.row
        arrays = {name: value[:rows] for name, value in self.series.items()}
        extras: dict[str, FloatArray] = {}
        controller = servo.controller if isinstance(servo, ControllerLayer) else servo
        logged = getattr(controller, "logged_series", None)
        if logged is not None:
            extras = {k: np.asarray(v, dtype=float) for k, v in logged().items()}
        return RunLog(
            t=self.t[:rows],
            compute_time=np.asarray(compute_s, dtype=float),
            metadata=metadata,
            extras=extras,
            **arrays,
        )


#: Fastest rate [Hz] of the motion layer in :func:`real_time_run`: the top of its typical band.
_MOTION_RATE_MAX_HZ = 500.0
#: Size of the move [rad] on every joint in :func:`real_time_run` (signs alternate).
_MOVE_RAD = 0.25
#: Distance [rad] kept from the joint limits by that move.
_LIMIT_MARGIN_RAD = 0.1


def real_time_run(
    robot: str,
    controller: str,
    *,
    rate_hz: float = 1000.0,
    duration_s: float = 5.0,
    pacing: PacingStrategy = PacingStrategy.BUSY_WAIT,
    fifo_priority: int | None = None,
    cpu_affinity: tuple[int, ...] | None = None,
    real_time: bool = True,
) -> dict[str, object]:
    """Run a registered joint-space controller on a built-in robot's MuJoCo plant (published
    friction simulated) in wall-clock real time and return the timing statistics — the body
    of ``roboctl rt``.

    The motion layer samples a rest-to-rest quintic (``home → home ± 0.25 rad``, signs
    alternating, in the first half of the run, then a hold) at the highest rate up to 500 Hz
    that divides ``rate_hz``, handed over to the servo layer by linear interpolation (with
    one motion period of lead, so there is no lag); the servo layer runs the controller at
    ``rate_hz``. The plant steps at ``1 / rate_hz`` or finer (at most 1 ms).

    Args:
        robot: Built-in robot name (``panda``, ``ur5``, ...).
        controller: Registered joint-space controller name (``pd_gravity``, ...).
        rate_hz: Servo rate [Hz].
        duration_s: Length of the run [s].
        pacing: How to wait for each deadline.
        fifo_priority: SCHED_FIFO priority during the run; ``None`` for the normal scheduler.
        cpu_affinity: CPUs to pin the run to; ``None`` leaves the affinity alone.
        real_time: Pace by the wall clock; False runs in simulated time (compute figures only).

    Returns:
        :meth:`ExecutorResult.to_dict` plus ``robot``, ``controller``, ``safety_trips`` (the
        controller runs behind a :class:`~roboctl.runtime.safety.SafetyController`) and
        tracking figures (``rms_joint_error_rad``).

    Raises:
        UnknownName: For an unknown robot or controller.
        ValueError: For a task-space controller, or a rate or duration that does not work.
    """
    # Imported here: the plant and the registry are needed only by this convenience entry.
    from roboctl.controllers.registry import build_controller, controller_entry
    from roboctl.models.builtin import robot_description
    from roboctl.plants.mujoco_plant import MujocoPlant
    from roboctl.trajectories.quintic import QuinticTrajectory

    if controller_entry(controller).task_space:
        raise ValueError(
            f"controller {controller!r} tracks a tool reference; real_time_run runs joint-space "
            "controllers (e.g. pd_gravity, computed_torque)"
        )
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz must be a positive number of hertz, got {rate_hz!r}")
    description = robot_description(robot)
    model = description.build_model()
    # A plant step of at most 1 ms that divides the servo period.
    timestep = 1.0 / (rate_hz * max(1, math.ceil(1000.0 / rate_hz - 1e-9)))
    plant = MujocoPlant(description, timestep=timestep, friction=description.friction)
    from roboctl.runtime.safety import SafetyController

    # Behind the safety layer, as on a robot: a trip ends in the safe hold, never in a NaN.
    law = SafetyController(
        build_controller(
            controller, model, control_period=1.0 / rate_hz, friction=description.friction
        ),
        model,
        control_period=1.0 / rate_hz,
    )
    signs = np.where(np.arange(model.dof) % 2 == 0, 1.0, -1.0)
    lo = model.limits.position_min + _LIMIT_MARGIN_RAD
    hi = model.limits.position_max - _LIMIT_MARGIN_RAD
    target = np.minimum(np.maximum(model.home + signs * _MOVE_RAD, lo), hi)
    trajectory = QuinticTrajectory(model.home, target, duration_s / 2, limits=model.limits)
    motion_rate = rate_hz / math.ceil(rate_hz / _MOTION_RATE_MAX_HZ - 1e-9)
    executor = MultiRateExecutor(
        plant,
        [
            ScheduledLayer(
                LayerRole.MOTION, TrajectoryLayer(trajectory, lead_s=1.0 / motion_rate), motion_rate
            ),
            ScheduledLayer(LayerRole.SERVO, ControllerLayer(law), rate_hz, Handover.LINEAR),
        ],
    )
    options = RealTimeOptions(pacing=pacing, fifo_priority=fifo_priority, cpu_affinity=cpu_affinity)
    result = executor.run(
        duration_s, q0=model.home, real_time=options if real_time else None, record_log=True
    )
    summary = result.to_dict()
    summary["robot"] = robot
    summary["controller"] = controller
    summary["safety_trips"] = len(law.trips)
    if result.log is not None:
        error = result.log.joint_error
        summary["rms_joint_error_rad"] = float(np.sqrt(np.mean(error**2)))
    return summary
