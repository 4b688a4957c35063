"""simulate(): trajectory → controller → plant in simulated time — a thin convenience over the
engine (:class:`~roboctl.runtime.executor.MultiRateExecutor`) with one motion and one servo
layer at the control rate."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from roboctl._validation import ArrayLike
from roboctl.controllers.controller import Controller
from roboctl.estimators.estimator import Estimator
from roboctl.plants.plant import Plant
from roboctl.runtime.executor import (
    ControllerLayer,
    Handover,
    LayerRole,
    MultiRateExecutor,
    ScheduledLayer,
    TrajectoryLayer,
)
from roboctl.runtime.run_log import RunLog
from roboctl.trajectories.trajectory import Trajectory
from roboctl.types import FloatArray, JointReference


def control_loop(
    plant: Plant,
    controller: Controller,
    trajectory: Trajectory,
    *,
    control_period: float = 1e-3,
    estimator: Estimator | None = None,
    motion_rate_hz: float | None = None,
) -> MultiRateExecutor:
    """The engine wired for one controller following one reference at ``control_period`` [s].

    Construction checks everything that can be checked before running (see
    :class:`~roboctl.runtime.executor.MultiRateExecutor`).

    Args:
        plant: The robot.
        controller: The servo layer's law.
        trajectory: The joint or task reference, sampled by the motion layer.
        control_period: Servo period [s].
        estimator: Between the sensors and the layers; ``None`` passes the readings through.
        motion_rate_hz: Rate of the motion layer [Hz]; ``None`` samples the reference every
            servo tick (held). A slower rate samples it one motion period ahead and hands it
            over by linear interpolation, so the servo sees no lag.
    """
    if not control_period > 0:
        raise ValueError(
            f"control_period must be a positive number of seconds, got {control_period}"
        )
    servo = 1.0 / control_period
    motion = servo if motion_rate_hz is None else float(motion_rate_hz)
    if motion == servo:
        reference = ScheduledLayer(LayerRole.MOTION, TrajectoryLayer(trajectory), servo)
        handover = Handover.ZERO_ORDER_HOLD
    else:
        layer = TrajectoryLayer(trajectory, lead_s=1.0 / motion)
        reference = ScheduledLayer(LayerRole.MOTION, layer, motion)
        handover = Handover.LINEAR
    return MultiRateExecutor(
        plant,
        [reference, ScheduledLayer(LayerRole.SERVO, ControllerLayer(controller), servo, handover)],
        estimator=estimator,
    )


def simulate(
    plant: Plant,
    controller: Controller,
    trajectory: Trajectory,
    *,
    duration: float,
    control_period: float = 1e-3,
    estimator: Estimator | None = None,
    q0: ArrayLike | None = None,
    v0: ArrayLike | None = None,
    metadata: Mapping[str, Any] | None = None,
) -> RunLog:
    """Run ``trajectory → controller → plant`` for ``duration`` [s] and return the log.

    Args:
        plant: The simulated robot.
        controller: The control law.
        trajectory: The joint or task reference.
        duration: Simulated time [s], a whole number of control periods.
        control_period: Controller period [s], an integer multiple of ``plant.timestep``
            (else ValueError before anything runs).
        estimator: State estimator between the sensors and the controller (e.g. a Kalman
            velocity filter); ``None`` feeds the controller the readings.
        q0: Initial joint positions [rad]; the reference's (posture's) at t = 0 by default.
        v0: Initial joint velocities [rad/s]; zero by default.
        metadata: Extra entries for ``RunLog.metadata``.
    """
    engine = control_loop(
        plant, controller, trajectory, control_period=control_period, estimator=estimator
    )
    start = initial_position(trajectory) if q0 is None else q0
    result = engine.run(duration, q0=start, v0=v0, metadata=metadata)
    log = result.log
    if log is None:  # pragma: no cover - run() records a log by default
        raise RuntimeError("the engine recorded no log")
    return log


def initial_position(trajectory: Trajectory) -> FloatArray:
    """Where a run following ``trajectory`` starts by default [rad]: the joint reference at
    t = 0, or a task reference's posture."""
    start = trajectory.sample(0.0)
    return start.q if isinstance(start, JointReference) else start.posture
