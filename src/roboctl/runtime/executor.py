"""The engine: the one closed loop of roboctl. Planning, motion, force and joint-servo layers,
each at its own rate, drive one plant — in simulated time, in wall-clock real time, against a
robot behind a link, or one Gymnasium step at a time.

**Schedule.** The base tick runs at the fastest layer's rate, which must be the servo's; every
other rate must divide it into a whole number of base ticks (``base / rate`` an integer), else
construction fails with a ValueError listing rates that work. Layer ``i`` with divisor
``d_i = base / rate_i`` is released at base ticks ``k = 0, d_i, 2 d_i, …``; at time
``t_k = k / base_rate`` [s] in simulated time, and at wall-clock deadline
``start + t_k`` in real time.

**Order within a tick.** The estimator folds in the latest sensor reading; then the layers
that are due run slower first, in :class:`LayerRole` order — planning → motion → force →
servo — so a faster layer always sees the output its slower neighbour produced in the same
tick. Then the servo layer's :class:`TorqueCommand` is held on the plant for one base period
(``plant.step(tau, substeps)``) and the recorder writes the tick's row of the
:class:`~roboctl.runtime.run_log.RunLog`.

**Hand-over.** Each layer receives, besides the robot state, the output of the next slower
layer present (its *upstream*), handed over as the layer's :class:`Handover` says:

* ``ZERO_ORDER_HOLD``: the upstream's latest output ``y_j`` (produced at ``T_j ≤ t``);
* ``LINEAR``: ``y_{j−1} + s (y_j − y_{j−1})`` with ``s = (t − T_j) · rate_up ∈ [0, 1)`` —
  a ramp from the previous output to the latest over one upstream period. Interpolating
  without predicting costs one upstream period of lag; a :class:`TrajectoryLayer` with
  ``lead_s`` equal to its period cancels it (then the ramp passes through the trajectory's
  samples exactly). Before the upstream's second output, the first is held.

**Modes.** :meth:`MultiRateExecutor.run` covers a whole run; :meth:`MultiRateExecutor.start`
returns an :class:`EngineRun` that advances a given number of ticks at a time (what a
Gymnasium step does: one engine tick per environment step). Simulated time runs as fast as
possible; with :class:`RealTimeOptions` each tick waits for its wall-clock deadline. A robot
behind a link (:class:`~roboctl.runtime.udp_link.UdpRobotLink`) is a plant like any other: it
keeps its own clock, and a :class:`~roboctl.errors.CommunicationFault` from it ends the run,
tripping the servo's safety layer when there is one.

**Real time and overruns.** When a tick ends after the next tick's deadline, the engine
*skips* every tick whose deadline has passed rather than running them late to catch up, counts
them as deadline misses, and holds the last torque on the plant over the skipped ticks (what
a robot's drive does when no new command arrives). A slower layer whose release fell in the
skipped ticks runs once at the next tick that is executed.

:func:`~roboctl.runtime.simulate.simulate` is the special case of one :class:`TrajectoryLayer`
(motion) and one :class:`ControllerLayer` (servo) at the control rate, in simulated time.
"""

from __future__ import annotations

import copy
import enum
import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol, cast, runtime_checkable

import numpy as np
import pinocchio as pin

from roboctl._numba import kernel
from roboctl._validation import ArrayLike
from roboctl.controllers.controller import (
    Capability,
    Controller,
    PeriodBound,
    ReportsDiagnostics,
    describe_missing,
)
from roboctl.errors import CapabilityMissing, CommunicationFault, DimensionMismatch
from roboctl.estimators.estimator import Estimator
from roboctl.plants.plant import Brakes, Plant, SimulatedPlant, has_exact_readings
from roboctl.runtime.log_recorder import LogRecorder
from roboctl.runtime.pacing import (
    AppliedRealTime,
    Pacer,
    RealTimeOptions,
    real_time_process,
)
from roboctl.runtime.run_log import RunLog
from roboctl.runtime.timing import TimingRecorder, TimingStatistics
from roboctl.trajectories.trajectory import Trajectory
from roboctl.types import (
    FloatArray,
    JointReference,
    RobotState,
    SensorReading,
    TaskReference,
    TorqueCommand,
)

logger = logging.getLogger(__name__)

#: Relative tolerance when checking that a rate divides the base rate, that a duration spans a
#: whole number of base ticks, or that a period is a multiple of the plant step.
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


def substeps_per_tick(control_period: float, plant_timestep: float) -> int:
    """Plant steps per control tick; ValueError unless the ratio is a positive integer."""
    if not (math.isfinite(control_period) and control_period > 0):
        raise ValueError(
            f"control_period must be a positive number of seconds, got {control_period}"
        )
    ratio = control_period / plant_timestep
    substeps = round(ratio)
    if substeps < 1 or abs(ratio - substeps) > _RATIO_TOLERANCE * ratio:
        raise ValueError(
            f"control_period {control_period} s is not an integer multiple of the plant "
            f"timestep {plant_timestep} s (ratio {ratio:.6g}); choose e.g. "
            f"{max(substeps, 1) * plant_timestep:g} s"
        )
    return substeps


@runtime_checkable
class Layer(Protocol):
    """One layer of the control stack, updated at its own rate.

    ``reset`` is called once before the first tick of a run; ``update`` once per release of
    the layer. The servo layer's ``update`` returns a :class:`TorqueCommand`; other layers
    return whatever their downstream layer expects (a reference for a controller). Linear
    hand-over needs outputs that can be interpolated: a reference, a TorqueCommand, a float
    array or a float.

    A layer may also declare ``dof`` (checked against the plant's), ``requires`` (what it
    needs, a :class:`Capability`) and ``provides`` (what it gives the layers below it, e.g.
    a trajectory's ``JOINT_REFERENCE``).
    """

    def reset(self, state: RobotState) -> None:
        """Clear internal memory before a run starting at ``state``."""
        ...

    def update(self, t: float, state: RobotState, upstream: Any) -> Any:
        """The layer's output at time ``t`` [s], given the robot state and the next slower
        layer's output (``None`` for the slowest layer)."""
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
        trajectory: The joint or task reference.
        lead_s: How far ahead to sample [s]; set it to the layer's period under
            ``Handover.LINEAR`` downstream to cancel the interpolation's one-period lag.
    """

    def __init__(self, trajectory: Trajectory, *, lead_s: float = 0.0) -> None:
        if not (math.isfinite(lead_s) and lead_s >= 0):
            raise ValueError(f"lead_s must be a non-negative number of seconds, got {lead_s}")
        self.trajectory = trajectory
        self.lead_s = float(lead_s)
        self.provides: Capability = trajectory.provides
        self._sample = trajectory.sample

    @property
    def dof(self) -> int:
        """Number of joints of the trajectory."""
        return self.trajectory.dof

    def reset(self, state: RobotState) -> None:
        """Nothing to clear: a trajectory is a function of time."""

    def update(self, t: float, state: RobotState, upstream: Any) -> Any:
        """The reference at ``t + lead_s`` [s]; the state and upstream are not used."""
        return self._sample(t + self.lead_s)


class ControllerLayer:
    """A :class:`~roboctl.controllers.controller.Controller` as the servo (or force) layer:
    ``controller.compute(state, upstream)`` with the upstream's reference.

    The measured wrench reaches the controller only if it declares ``FT_SENSOR``.

    Args:
        controller: The control law.
    """

    def __init__(self, controller: Controller) -> None:
        self.controller = controller
        self.requires: Capability = controller.requires
        self._pass_wrench = bool(self.requires & Capability.FT_SENSOR)
        self._compute = controller.compute

    @property
    def dof(self) -> int:
        """Number of joints the controller commands."""
        return self.controller.dof

    def reset(self, state: RobotState) -> None:
        """Reset the controller (clears its memory, checks the state's dimensions)."""
        self._compute = self.controller.compute
        self.controller.reset(self._visible(state))

    def update(self, t: float, state: RobotState, upstream: Any) -> TorqueCommand:
        """Joint torques [N·m] for the state and the upstream reference."""
        if state.wrench is not None and not self._pass_wrench:
            state = RobotState(state.t, state.q, state.v)
        return self._compute(state, upstream)

    def _visible(self, state: RobotState) -> RobotState:
        if state.wrench is not None and not self._pass_wrench:
            return RobotState(t=state.t, q=state.q, v=state.v)
        return state


class ExecutorResult(NamedTuple):
    """What a run of the engine returns.

    Attributes:
        timing: Timing statistics per layer and per base tick.
        log: One row per executed base tick (``None`` if the run did not record one).
        applied: The real-time process settings the OS granted; ``None`` in simulated time.
        fault: The communication fault that ended the run early, or ``None``.
    """

    timing: TimingStatistics
    log: RunLog | None
    applied: AppliedRealTime | None
    fault: str | None = None

    def to_dict(self) -> dict[str, object]:
        """The timing statistics as a JSON-ready dictionary (see
        :meth:`TimingStatistics.to_dict`), plus the applied real-time settings and the fault."""
        result = self.timing.to_dict()
        applied = self.applied
        result["fifo_priority"] = None if applied is None else applied.fifo_priority
        result["cpu_affinity"] = (
            None if applied is None or applied.cpu_affinity is None else list(applied.cpu_affinity)
        )
        result["gc_paused"] = False if applied is None else applied.gc_paused
        result["fault"] = self.fault
        return result


class MultiRateExecutor:
    """The engine: runs layers at their own rates on one plant (see the module docstring for
    the schedule, the order within a tick, the hand-over, the modes and overruns).

    Construction checks everything that can be checked before the first tick: the roles and
    rates, the plant step against the base period, every layer's joints against the plant's,
    every layer's requirements against what the plant, the estimator and the layers above it
    provide, and each period-bound law's design period against its layer's rate.

    Args:
        plant: What takes the torques: a simulated plant, or a link to a robot.
        layers: The layers, any order (they run in :class:`LayerRole` order); exactly one
            per role used, a SERVO layer required, rates non-decreasing from planning to
            servo, each dividing the servo rate.
        estimator: Turns sensor readings into the state the layers see, once per base
            tick; ``None`` hands them the readings.
        clock_ns: Monotonic clock [ns] for pacing and compute times; a test may inject one.

    Raises:
        ValueError: For a rate that does not divide the servo rate (the rates that do are
            listed), a base period that is not a multiple of ``plant.timestep``, a missing
            servo layer, a repeated role, or a law run at another period than its own.
        DimensionMismatch: For a layer with a ``dof`` other than the plant's.
        CapabilityMissing: For a layer that requires what nothing in the setup provides.
    """

    def __init__(
        self,
        plant: Plant,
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
        self.plant = plant
        self.layers: tuple[ScheduledLayer, ...] = tuple(ordered)
        self.estimator = estimator
        self.clock_ns = clock_ns
        self.base_rate_hz = base
        self.divisors: tuple[int, ...] = tuple(_divisor(s, base) for s in ordered)
        self.substeps = substeps_per_tick(1.0 / base, plant.timestep)
        provided = Capability.MODEL | plant.provides
        if estimator is not None:
            provided |= estimator.provides
        for scheduled, divisor in zip(ordered, self.divisors, strict=True):
            layer = scheduled.layer
            dof = getattr(layer, "dof", None)
            if dof is not None and dof != plant.dof:
                raise DimensionMismatch(f"{scheduled.name} layer joints", (plant.dof,), (dof,))
            requires: Capability = getattr(layer, "requires", Capability.NONE)
            missing = requires & ~provided
            if missing:
                name = _layer_name(layer)
                raise CapabilityMissing(
                    f"{name} ({scheduled.name} layer) requires {describe_missing(missing)}, "
                    "which this setup does not provide; add it or pick another controller",
                    missing=missing,
                )
            _check_period(scheduled, divisor / base)
            provided |= getattr(layer, "provides", Capability.NONE)
        self.provided = provided
        if any(s.handover is Handover.LINEAR for s in ordered):
            _warm_ramp(plant.dof)
        self._truth: Callable[[], RobotState] | None = None
        self._tool_wrench: Callable[[], FloatArray] | None = None
        if isinstance(plant, SimulatedPlant):
            self._truth = plant.ground_truth
            self._tool_wrench = plant.tool_wrench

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
        metadata: Mapping[str, Any] | None = None,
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
            Timing statistics, the log, the real-time settings that were applied, and the
            communication fault that ended the run early, if any.
        """
        ticks = self.ticks(duration)
        if real_time is None:
            run = EngineRun(self, ticks, q0, v0, None, None, record_log)
            run.advance()
            return run.finish(metadata)
        with real_time_process(real_time) as applied:
            run = EngineRun(self, ticks, q0, v0, real_time, applied, record_log)
            run.advance()
            return run.finish(metadata)

    def start(
        self,
        q0: ArrayLike,
        v0: ArrayLike | None = None,
        *,
        max_ticks: int,
        record_log: bool = False,
    ) -> EngineRun:
        """Begin a run in simulated time that the caller advances (e.g. a Gymnasium step).

        Args:
            q0: Initial joint positions [rad].
            v0: Initial joint velocities [rad/s]; zero by default.
            max_ticks: Most base ticks the run may take (sizes the log and the timing).
            record_log: Record a :class:`RunLog`.
        """
        if isinstance(max_ticks, bool) or not isinstance(max_ticks, int) or max_ticks < 1:
            raise ValueError(f"max_ticks must be a positive integer, got {max_ticks!r}")
        return EngineRun(self, max_ticks, q0, v0, None, None, record_log)


class EngineRun:
    """One run of the engine in progress (see :meth:`MultiRateExecutor.start`).

    Attributes:
        reading: The latest sensor reading.
        state: The state the layers saw at the last executed tick (the estimator's output).
        tick: Index of the next base tick.
        fault: The communication fault that ended the run, or ``None``.
    """

    def __init__(
        self,
        engine: MultiRateExecutor,
        ticks: int,
        q0: ArrayLike,
        v0: ArrayLike | None,
        options: RealTimeOptions | None,
        applied: AppliedRealTime | None,
        record_log: bool,
    ) -> None:
        self.engine = engine
        self.capacity = ticks
        self.options = options
        self.applied = applied
        self.fault: str | None = None
        self.tick = 0
        scheduled = engine.layers
        self._recorders = [
            TimingRecorder(s.name, s.rate_hz, (ticks - 1) // d + 1)
            for s, d in zip(scheduled, engine.divisors, strict=True)
        ]
        self._tick_recorder = TimingRecorder("tick", engine.base_rate_hz, ticks)
        estimated = engine.estimator is not None
        self._log = (
            LogRecorder(
                engine.plant.dof,
                ticks,
                estimated,
                engine._truth,
                engine._tool_wrench,
                # Ideal sensors: the true state is the readings; the plant is not asked.
                exact_readings=has_exact_readings(engine.plant),
                prefault=options is not None,
            )
            if record_log
            else None
        )
        count = len(scheduled)
        self._latest: list[Any] = [None] * count
        self._previous: list[Any] = [None] * count
        self._produced_at = [0.0] * count
        self._ramps: list[_Ramp] = [_Ramp(None, None, 1)] * count
        self._last_release = [-1] * count
        plant, estimator = engine.plant, engine.estimator
        self.reading: SensorReading = plant.reset(q0, v0)
        reading = self.reading
        self.state: RobotState = (
            RobotState(reading.t, reading.q, reading.v, reading.wrench)
            if estimator is None
            else estimator.reset(reading)
        )
        if options is not None:  # before the layers are reset: the copies are thrown away
            _warm_up(engine, reading, self.state, self._log)
        for s in scheduled:
            s.layer.reset(self.state)
        self._guard = _safety_layer(engine)
        if self._guard is not None:
            # The safety layer's STOPPED engages the plant's brakes, as a robot's does.
            self._guard.bind_brakes(plant if isinstance(plant, Brakes) else None)
        self._pacer = Pacer(options.pacing, clock_ns=engine.clock_ns) if options else None
        # Every layer due every tick, each holding its upstream: the lean loop (simulate's
        # case, a Gymnasium step, a single-rate real-time servo).
        self._lockstep = all(
            d == 1 and s.handover is Handover.ZERO_ORDER_HOLD
            for s, d in zip(scheduled, engine.divisors, strict=True)
        )
        self._stamps: list[int] = []
        self._stamped_ticks: list[int] = []  # in real time, which tick each row of stamps is
        self._servo_stamps: list[int] = []  # advance()'s: servo start, end, deadline, tick's
        self._wall_start = engine.clock_ns()
        period_ns = 1e9 / engine.base_rate_hz
        # The first deadline one period ahead, so that setting up does not make tick 0 late.
        self._t0 = self._wall_start + (round(period_ns) if options is not None else 0)

    @property
    def done(self) -> bool:
        """Whether the run has reached its last tick or ended on a fault."""
        return self.tick >= self.capacity or self.fault is not None

    def advance(self, ticks: int | None = None) -> SensorReading:
        """Run ``ticks`` more base ticks (default: to the end of the run) and return the
        latest sensor reading.

        Raises:
            ValueError: If the run has fewer ticks left than asked for.
            SimulationDiverged: If the plant diverges (the run cannot go on).
        """
        end = self.capacity if ticks is None else self.tick + ticks
        if end > self.capacity:
            raise ValueError(
                f"{ticks} more ticks exceed the run's {self.capacity} (at tick {self.tick})"
            )
        if self.fault is not None:
            return self.reading
        if self._lockstep:
            return self._advance_lockstep(end)
        engine = self.engine
        plant, estimator, clock = engine.plant, engine.estimator, engine.clock_ns
        scheduled = engine.layers
        layers = [s.layer.update for s in scheduled]
        handovers = [s.handover for s in scheduled]
        rates = [float(s.rate_hz) for s in scheduled]
        divisors = engine.divisors
        count = len(layers)
        servo = count - 1
        base = engine.base_rate_hz
        substeps = engine.substeps
        step = plant.step
        pacer = self._pacer
        real_time = pacer is not None
        t0 = self._t0
        period_ns = 1e9 / base
        layer_period_ns = [1e9 / r for r in rates]
        latest, previous, ramps = self._latest, self._previous, self._ramps
        servo_update = layers[-1]
        compute, strip_wrench = _direct_compute(scheduled[-1].layer)
        # The servo's and the tick's timing, six clock readings a tick in one flat list (two
        # method calls fewer a tick), handed to their recorders by _summarise_stamps.
        stamp = self._servo_stamps.append
        servo_ns = round(layer_period_ns[-1])
        produced_at, last_release = self._produced_at, self._last_release
        recorders = self._recorders
        log = self._log
        reading, state = self.reading, self.state
        k = self.tick
        command: TorqueCommand | None = None
        while k < end:
            if pacer is not None:
                wake = pacer.wait_until(t0 + round(k * period_ns))
                tick_deadline = t0 + round((k + 1) * period_ns)
            else:
                wake = clock()
                tick_deadline = wake + round(period_ns)
            t = k / base
            if k > 0:
                state = (
                    _new_state(RobotState, (reading.t, reading.q, reading.v, reading.wrench))
                    if estimator is None
                    else estimator.update(reading)
                )
            upstream: Any = None
            for i in range(servo):  # the slower layers, each when it is due
                release = k // divisors[i]
                if release != last_release[i]:
                    last_release[i] = release
                    start = clock()
                    output = layers[i](t, state, upstream)
                    finish = clock()
                    if real_time:
                        deadline = t0 + round((release + 1) * divisors[i] * period_ns)
                    else:
                        deadline = start + round(layer_period_ns[i])
                    recorders[i].record(start, finish, deadline)
                    previous[i] = latest[i] if latest[i] is not None else output
                    latest[i] = output
                    produced_at[i] = t
                    if handovers[i + 1] is Handover.LINEAR:
                        ramps[i] = _Ramp(previous[i], output, divisors[i])
                if handovers[i + 1] is Handover.ZERO_ORDER_HOLD:
                    upstream = latest[i]
                else:
                    upstream = ramps[i].at((t - produced_at[i]) * rates[i])
            # The servo runs every base tick.
            start = clock()
            if compute is None:
                output = servo_update(t, state, upstream)
            elif strip_wrench and state.wrench is not None:
                output = compute(RobotState(state.t, state.q, state.v), upstream)
            else:
                output = compute(state, upstream)
            servo_end = clock()
            if not isinstance(output, TorqueCommand):
                raise _not_a_torque(output)
            command = output
            if log is not None:
                log.record(t, reading, state, upstream, command)
            try:
                reading = step(command.tau, substeps)
            except CommunicationFault as e:
                stamp(start)
                stamp(servo_end)
                stamp(tick_deadline if real_time else start + servo_ns)
                stamp(wake)
                stamp(clock())
                stamp(tick_deadline)
                self._end_on_fault(e, reading)
                k += 1
                break
            finish = clock()
            stamp(start)
            stamp(servo_end)
            stamp(tick_deadline if real_time else start + servo_ns)
            stamp(wake)
            stamp(finish)
            stamp(tick_deadline)
            k += 1
            if real_time and finish > tick_deadline:
                held = k
                k = _next_due(k, end, t0, period_ns, finish)
                if k > held:  # the drive holds the last torque over the skipped ticks
                    if log is not None:
                        log.close(reading.tau_applied)  # the row's, not the hold's
                    reading = step(command.tau, substeps * (k - held))
        if log is not None:
            log.close(reading.tau_applied)
        self.tick = k
        self.reading, self.state = reading, state
        return reading

    def _advance_lockstep(self, end: int) -> SensorReading:
        """The loop when every layer runs every tick and holds its upstream (simulate's case,
        a Gymnasium step, a single-rate real-time servo): the same order within a tick, the
        same pacing and overrun skipping as :meth:`advance`, with the timing taken as a flat
        list of clock readings (wake, each layer's start and end, the tick's end) and
        summarised once, at :meth:`finish`. In simulated time a tick wakes when the previous
        one ends (one clock reading fewer a tick; the loop's own bookkeeping is then the
        tick's, as it should be)."""
        engine = self.engine
        plant, estimator, clock = engine.plant, engine.estimator, engine.clock_ns
        layers = [s.layer for s in engine.layers]
        updates = [layer.update for layer in layers]
        upstream_layers, servo = updates[:-1], updates[-1]
        # simulate's pair, a trajectory feeding a controller, called without the layers'
        # wrappers (two Python calls fewer a tick; what the wrappers do is done here).
        sample: Callable[[float], Any] | None = None
        compute: Callable[[RobotState, Any], TorqueCommand] | None = None
        strip_wrench, lead = False, 0.0
        if len(layers) == 2 and type(layers[0]) is TrajectoryLayer:
            compute, strip_wrench = _direct_compute(layers[1])
            sample, lead = layers[0]._sample, layers[0].lead_s
        base = engine.base_rate_hz
        substeps = engine.substeps
        step = plant.step
        stamp = self._stamps.append
        log = self._log
        record = None if log is None else log.record
        reading, state = self.reading, self.state
        pacer, t0 = self._pacer, self._t0
        period_ns = 1e9 / base
        stamped = self._stamped_ticks.append
        k = self.tick
        last = clock()
        while k < end:
            if pacer is None:
                stamp(last)
            else:
                stamp(pacer.wait_until(t0 + round(k * period_ns)))
                stamped(k)
            t = k / base
            if k > 0:
                state = (
                    _new_state(RobotState, (reading.t, reading.q, reading.v, reading.wrench))
                    if estimator is None
                    else estimator.update(reading)
                )
            if compute is not None and sample is not None:
                stamp(clock())
                upstream = sample(t + lead)
                handed = clock()  # the sample's end is the law's start
                stamp(handed)
                stamp(handed)
                if strip_wrench and state.wrench is not None:
                    command = compute(RobotState(state.t, state.q, state.v), upstream)
                else:
                    command = compute(state, upstream)
                stamp(clock())
            else:
                upstream = None
                for update in upstream_layers:
                    stamp(clock())
                    upstream = update(t, state, upstream)
                    stamp(clock())
                stamp(clock())
                command = servo(t, state, upstream)
                stamp(clock())
            if not isinstance(command, TorqueCommand):
                raise _not_a_torque(command)
            if record is not None:
                record(t, reading, state, upstream, command)
            try:
                reading = step(command.tau, substeps)
            except CommunicationFault as e:
                stamp(clock())
                self._end_on_fault(e, reading)
                k += 1
                break
            last = clock()
            stamp(last)
            k += 1
            if pacer is not None and last > t0 + round(k * period_ns):
                held = k
                k = _next_due(k, end, t0, period_ns, last)
                if k > held:  # the drive holds the last torque over the skipped ticks
                    if log is not None:
                        log.close(reading.tau_applied)  # the row's, not the hold's
                    reading = step(command.tau, substeps * (k - held))
        if log is not None:
            log.close(reading.tau_applied)
        self.tick = k
        self.reading, self.state = reading, state
        return reading

    def _summarise_stamps(self) -> None:
        """Hand the flat clock readings of the lockstep loop (or the servo's and the tick's of
        :meth:`advance`) to the timing recorders."""
        if self._servo_stamps:
            rows = len(self._servo_stamps) // 6
            flat = np.array(self._servo_stamps[: rows * 6], dtype=np.int64).reshape(rows, 6)
            self._servo_stamps.clear()
            self._recorders[-1].extend(flat[:, 0], flat[:, 1], flat[:, 2])
            self._tick_recorder.extend(flat[:, 3], flat[:, 4], flat[:, 5])
        if not self._stamps:
            return
        count = len(self._recorders)
        width = 2 + 2 * count
        rows = len(self._stamps) // width
        stamps = np.array(self._stamps[: rows * width], dtype=np.int64).reshape(rows, width)
        self._stamps.clear()
        period_ns = self._tick_recorder.period_ns
        if self._stamped_ticks:  # real time: each tick is due by the start of the next
            ticks = np.array(self._stamped_ticks[:rows], dtype=np.int64)
            self._stamped_ticks.clear()
            deadline = self._t0 + np.round((ticks + 1) * period_ns).astype(np.int64)
        else:  # simulated time: "would keep up" means within one period of its start
            deadline = stamps[:, 0] + round(period_ns)
        for i, recorder in enumerate(self._recorders):
            start, end = stamps[:, 1 + 2 * i], stamps[:, 2 + 2 * i]
            recorder.extend(start, end, deadline if self._pacer else start + round(period_ns))
        self._tick_recorder.extend(stamps[:, 0], stamps[:, -1], deadline)

    def _end_on_fault(self, fault: CommunicationFault, reading: SensorReading) -> None:
        """The robot is lost: close the tick's log row (nothing was applied), trip the
        servo's safety layer if it has one, and end the run."""
        if self._log is not None:
            self._log.close(np.full(self.engine.plant.dof, np.nan))
        message, t = str(fault), reading.t
        self.fault = message
        logger.warning("communication fault, run ended: %s", message)
        from roboctl.runtime.safety import SafetyController  # the runtime's own wrapper
        from roboctl.runtime.safety_events import TripSource

        servo = self.engine.layers[-1].layer
        controller = servo.controller if isinstance(servo, ControllerLayer) else servo
        if isinstance(controller, SafetyController):
            controller.trip(TripSource.COMMUNICATION, message, t)

    def finish(self, metadata: Mapping[str, Any] | None = None) -> ExecutorResult:
        """End the run: timing statistics and the log of the executed ticks."""
        engine = self.engine
        # The run's own time: summarising its timing and laying out its log come after.
        wall_time = (engine.clock_ns() - self._wall_start) * 1e-9
        self._summarise_stamps()
        real_time = self.options is not None
        ticks = self.tick
        layer_timing = tuple(
            recorder.summary(scheduled=(ticks - 1) // d + 1 if ticks else 0, real_time=real_time)
            for recorder, d in zip(self._recorders, engine.divisors, strict=True)
        )
        duration = ticks / engine.base_rate_hz
        timing = TimingStatistics(
            real_time=real_time,
            pacing=None if self.options is None else self.options.pacing.name,
            base_rate_hz=engine.base_rate_hz,
            duration_s=duration,
            wall_time_s=wall_time,
            overall=self._tick_recorder.summary(scheduled=ticks, real_time=real_time),
            layers=layer_timing,
        )
        run_log = None
        if self._log is not None:
            plant, estimator = engine.plant, engine.estimator
            servo = engine.layers[-1].layer
            info: dict[str, Any] = {
                "controller": _layer_name(servo),
                "plant": type(plant).__name__,
                "estimator": None if estimator is None else type(estimator).__name__,
                "control_period": 1.0 / engine.base_rate_hz,
                "plant_timestep": plant.timestep,
                "duration": duration,
                "wall_time": wall_time,
                "realtime_factor": duration / wall_time if wall_time > 0 else float("inf"),
                "layers": {s.name: s.rate_hz for s in engine.layers},
                "real_time": real_time,
            }
            if self.fault is not None:
                info["fault"] = self.fault
            info.update(_safety_metadata(self._guard))
            info.update(metadata or {})
            compute_s: FloatArray = self._recorders[-1].compute_ns.astype(float) * 1e-9
            controller = servo.controller if isinstance(servo, ControllerLayer) else servo
            diagnostics: Mapping[str, FloatArray] = {}
            if isinstance(controller, ReportsDiagnostics):
                diagnostics = controller.diagnostics()
            run_log = self._log.finish(info, compute_s, diagnostics)
        return ExecutorResult(timing=timing, log=run_log, applied=self.applied, fault=self.fault)

    @property
    def start_times_ns(self) -> FloatArray:
        """Wall-clock start [ns] of each executed base tick, on the engine's clock."""
        self._summarise_stamps()
        return self._tick_recorder.start_ns.astype(float)


def _direct_compute(layer: Any) -> tuple[Callable[[RobotState, Any], Any] | None, bool]:
    """A :class:`ControllerLayer`'s ``controller.compute`` (bound after the layer's reset),
    for the loops to call without the layer's wrapper, and whether to strip the wrench from
    the state first (what the wrapper does); ``(None, False)`` for any other layer."""
    if type(layer) is not ControllerLayer:
        return None, False
    return layer._compute, not layer._pass_wrench


def _warm_up(
    engine: MultiRateExecutor, reading: SensorReading, state: RobotState, log: LogRecorder | None
) -> None:
    """Two ticks' work on copies of the estimator and the layers, and two log rows on a
    scratch table, before a real-time run's first deadline: a compiled kernel's first call in
    a process loads its machine code from the disk cache (10-20 ms for a law's), and a tick
    cannot spare that. Each layer sees its upstream's outputs as the run hands them over (held
    samples, and a ramp's rows for a linear hand-over), so every argument type a tick passes
    is met here. Parts that cannot be copied (a socket, a device handle) are not warmed: the
    first ticks may then run late, as the timing statistics would show."""
    try:
        estimator = copy.deepcopy(engine.estimator)
        layers = copy.deepcopy([s.layer for s in engine.layers])
    except Exception as e:  # any part may refuse a copy; the run goes on
        logger.info("not warmed up before the run (%s: %s)", type(e).__name__, e)
        return
    try:
        if estimator is not None:
            estimator.reset(reading)
            state = estimator.update(reading)
        outputs: list[Any] = [None, None]
        base = engine.base_rate_hz
        for scheduled, layer, divisor in zip(engine.layers, layers, engine.divisors, strict=True):
            layer.reset(state)
            upstream = outputs
            if scheduled.handover is Handover.LINEAR and outputs[0] is not None:
                upstream = [outputs[0], _Ramp(outputs[0], outputs[1], 2).at(0.5)]
            outputs = [
                layer.update(k * divisor / base, state, given) for k, given in enumerate(upstream)
            ]
        if log is not None:
            log.warm(reading, state, upstream, outputs[-1])
    except Exception as e:  # the copies fail on their own; the run will show its faults
        logger.info("not warmed up before the run (%s: %s)", type(e).__name__, e)


def _not_a_torque(output: object) -> TypeError:
    return TypeError(
        f"the servo layer returned {type(output).__name__}, not a TorqueCommand; the servo "
        "layer must produce the torque sent to the plant"
    )


def _next_due(k: int, end: int, t0: int, period_ns: float, now: int) -> int:
    """After an overrun, the first tick from ``k`` whose deadline has not passed at ``now``
    [ns]: the engine skips the others rather than running them late."""
    while k < end and t0 + round(k * period_ns) < now:
        k += 1
    return k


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


def _check_period(scheduled: ScheduledLayer, period: float) -> None:
    """A law designed for one control period must run at it."""
    layer = scheduled.layer
    controller = layer.controller if isinstance(layer, ControllerLayer) else layer
    if not isinstance(controller, PeriodBound):
        return
    design = float(controller.control_period)
    if abs(design - period) > _RATIO_TOLERANCE * period:
        raise ValueError(
            f"{type(controller).__name__} was built for a control period of {design:g} s but "
            f"the {scheduled.name} layer runs it every {period:g} s ({1 / period:g} Hz); build "
            f"it with control_period={period:g} or run the layer at {1 / design:g} Hz"
        )


def _safety_layer(engine: MultiRateExecutor) -> Any:
    """The servo's :class:`~roboctl.runtime.safety.SafetyController`, or ``None``."""
    from roboctl.runtime.safety import SafetyController  # the runtime's own wrapper

    servo = engine.layers[-1].layer
    controller = servo.controller if isinstance(servo, ControllerLayer) else servo
    return controller if isinstance(controller, SafetyController) else None


def _safety_metadata(guard: Any) -> dict[str, Any]:
    """What the log records of the safety layer: whether the run had one, its final state,
    its trips and when it engaged the brakes [s since the start; ``None``: never]."""
    if guard is None:
        return {"safety": False}
    tick = guard.brakes_engaged_tick
    return {
        "safety": True,
        "safety_state": guard.mode.value,
        "safety_trips": [
            {"t": trip.t, "source": trip.source.value, "reason": trip.reason, "tick": trip.tick}
            for trip in guard.trips
        ],
        "brakes_engaged_at": None if tick is None else tick * guard.control_period,
    }


def _layer_name(layer: Any) -> str:
    if isinstance(layer, ControllerLayer):
        return type(layer.controller).__name__
    return type(layer).__name__


#: ``tuple.__new__`` of the state built from each reading: the named tuple's generated
#: ``__new__`` is a Python function around it that costs as much again.
_new_state = cast(Callable[[type, tuple[object, ...]], RobotState], tuple.__new__)
#: ``tuple.__new__`` of a joint reference: the named tuple's generated ``__new__`` is a Python
#: function around it that costs as much again, and a ramp hands out one every servo tick.
_new_reference = cast(Callable[[type, tuple[object, ...]], JointReference], tuple.__new__)


@kernel
def _ramp_table(
    a_t: float, b_t: float, ends: FloatArray, times: FloatArray, table: FloatArray
) -> None:
    """Row ``j`` of the linear ramp from reference ``a`` to ``b`` at ``s = j / ticks``:
    ``times[j] = a.t + s (b.t − a.t)`` and ``table[:, j] = a + s (b − a)`` for q, v, a, with
    ``ends`` the stacked ``(a.q, a.v, a.a, b.q, b.v, b.a)`` (the NumPy code's operations in its
    order, so the same bits). Stacked, the references' arrays reach the kernel as one fresh
    array: one compiled signature whether they are writeable or not (a new signature met in
    a run loads its machine code there, ~4 ms)."""
    ticks = times.shape[0]
    for j in range(ticks):
        s = j / ticks
        times[j] = a_t + s * (b_t - a_t)
        for row in range(3):
            for i in range(ends.shape[1]):
                start = ends[row, i]
                table[row, j, i] = start + s * (ends[row + 3, i] - start)


def _warm_ramp(dof: int) -> None:
    """Call the ramp's kernel once: its first call in a process loads its machine code (a
    good part of a second), which a real-time run must not pay at its first slower tick."""
    _ramp_table(0.0, 1.0, np.zeros((6, dof)), np.empty(2), np.empty((3, 2, dof)))


class _Ramp:
    """Linear hand-over from an upstream layer's previous output ``a`` to its latest ``b``:
    ``at(s)`` is ``a + s (b − a)`` for ``s ∈ (0, 1)``, ``a`` before and ``b`` after (an upstream
    that missed a release is held). The work is done once per upstream output: a joint
    reference's ramp is tabulated at the ``ticks`` base ticks of one upstream period (``s =
    j / ticks``), so a servo tick between two upstream outputs only picks a row."""

    def __init__(self, a: Any, b: Any, ticks: int) -> None:
        self.a, self.b = a, b
        self._kind = "same" if a is b else _kind_of(a)
        if self._kind == "joint":
            # One compiled call for the table (fourteen NumPy calls, 15 µs, landing in the one
            # servo tick that also runs the slower layer: at 10 kHz, its worst tick).
            self._ticks = ticks
            self._table = np.empty((3, ticks, a.q.size))
            times = np.empty(ticks)
            ends = np.concatenate((a.q, a.v, a.a, b.q, b.v, b.a), dtype=np.float64)
            ends = ends.reshape(6, a.q.size)
            _ramp_table(float(a.t), float(b.t), ends, times, self._table)
            self._t = times.tolist()
            self._q, self._v, self._a = self._table
        elif self._kind == "task":
            # Position and orientation apart (a straight line and a slerp), as the Cartesian
            # trajectories are built, rather than along the SE(3) screw, which bends the path.
            self._rotation_a = a.pose.rotation
            self._angle = pin.log3(self._rotation_a.T @ b.pose.rotation)
            self._dp = b.pose.translation - a.pose.translation
        elif self._kind == "value":
            self._delta = b - a

    def at(self, s: float) -> Any:
        """The handed-over output at ``s`` upstream periods after the latest output."""
        a, b, kind = self.a, self.b, self._kind
        if s <= 0.0:
            return a
        if s >= 1.0 or kind == "same":
            return b
        if kind == "joint":
            j = round(s * self._ticks)
            if j < self._ticks and abs(j - s * self._ticks) < 1e-9 * self._ticks:  # tabulated
                return _new_reference(
                    JointReference, (self._t[j], self._q[j], self._v[j], self._a[j])
                )
            return JointReference(
                a.t + s * (b.t - a.t),
                a.q + s * (b.q - a.q),
                a.v + s * (b.v - a.v),
                a.a + s * (b.a - a.a),
            )
        if kind == "task":
            rotation = self._rotation_a @ pin.exp3(s * self._angle)
            return TaskReference(
                t=a.t + s * (b.t - a.t),
                pose=pin.SE3(rotation, a.pose.translation + s * self._dp),
                twist=a.twist + s * (b.twist - a.twist),
                acceleration=a.acceleration + s * (b.acceleration - a.acceleration),
                posture=a.posture + s * (b.posture - a.posture),
                wrench=b.wrench if a.wrench is None else a.wrench + s * (b.wrench - a.wrench),
                normal=b.normal,
            )
        if kind == "torque":
            return TorqueCommand(tau=a.tau + s * (b.tau - a.tau))
        return a + s * self._delta


def _kind_of(output: Any) -> str:
    if isinstance(output, JointReference):
        return "joint"
    if isinstance(output, TaskReference):
        return "task"
    if isinstance(output, TorqueCommand):
        return "torque"
    if isinstance(output, np.ndarray | float):
        return "value"
    raise TypeError(
        f"linear hand-over cannot interpolate {type(output).__name__}; output a JointReference, "
        "a TaskReference, a TorqueCommand, a float array or a float, or use "
        "Handover.ZERO_ORDER_HOLD"
    )
