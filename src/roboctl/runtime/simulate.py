"""simulate(): trajectory → controller → plant, in simulated time, as fast as possible."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from roboctl.controllers.controller import Capability, Controller
from roboctl.errors import DimensionMismatch, RoboctlError
from roboctl.estimators.estimator import Estimator
from roboctl.plants.plant import Plant
from roboctl.runtime.run_log import RunLog
from roboctl.trajectories.trajectory import Trajectory
from roboctl.types import FloatArray, RobotState, SensorReading

#: Relative tolerance when checking that the control period is a multiple of the plant step.
_PERIOD_TOLERANCE = 1e-9


def substeps_per_tick(control_period: float, plant_timestep: float) -> int:
    """Plant steps per control tick; ValueError unless the ratio is a positive integer."""
    if not (np.isfinite(control_period) and control_period > 0):
        raise ValueError(
            f"control_period must be a positive number of seconds, got {control_period}"
        )
    ratio = control_period / plant_timestep
    substeps = round(ratio)
    if substeps < 1 or abs(ratio - substeps) > _PERIOD_TOLERANCE * ratio:
        raise ValueError(
            f"control_period {control_period} s is not an integer multiple of the plant "
            f"timestep {plant_timestep} s (ratio {ratio:.6g}); choose e.g. "
            f"{max(substeps, 1) * plant_timestep:g} s"
        )
    return substeps


class ClosedLoop:
    """A controller, a plant and a reference, wired for one run.

    Construction checks everything that can be checked before running: dimensions, the
    period ratio and the controller's declared requirements.

    Args:
        plant: The simulated robot.
        controller: The control law.
        trajectory: The joint reference.
        control_period: Time between controller ticks [s]; an integer multiple of
            ``plant.timestep``.
        estimator: Turns sensor readings into the state the controller sees; ``None`` hands
            the controller the readings themselves.
    """

    def __init__(
        self,
        plant: Plant,
        controller: Controller,
        trajectory: Trajectory,
        *,
        control_period: float = 1e-3,
        estimator: Estimator | None = None,
    ) -> None:
        for name, dof in (("controller", controller.dof), ("trajectory", trajectory.dof)):
            if dof != plant.dof:
                raise DimensionMismatch(f"{name} joints", (plant.dof,), (dof,))
        provided = Capability.MODEL
        if plant.measures_wrench:
            provided |= Capability.FT_SENSOR
        if estimator is not None and getattr(estimator, "observer", None) is not None:
            provided |= Capability.FT_SENSOR  # an estimated wrench fills RobotState.wrench
        missing = controller.requires & ~provided
        if missing:
            raise RoboctlError(
                f"{type(controller).__name__} requires {missing}, which this setup does not "
                "provide; configure a force/torque sensor or pick another controller"
            )
        self.plant = plant
        self.controller = controller
        self.trajectory = trajectory
        self.estimator = estimator
        # The measured wrench reaches the controller only if it declared it needs one.
        self._pass_wrench = bool(controller.requires & Capability.FT_SENSOR) and (
            plant.measures_wrench
        )
        self.control_period = float(control_period)
        self.substeps = substeps_per_tick(control_period, plant.timestep)

    def run(
        self,
        duration: float,
        *,
        q0: np.ndarray | None = None,
        v0: np.ndarray | None = None,
        metadata: dict[str, Any] | None = None,
    ) -> RunLog:
        """Run for ``duration`` [s] from ``(q0, v0)`` (default: the reference at t = 0, at
        rest) and return the log, one row per tick."""
        if not (np.isfinite(duration) and duration >= self.control_period):
            raise ValueError(
                f"duration must be at least one control period ({self.control_period} s), "
                f"got {duration}"
            )
        ticks = round(duration / self.control_period)
        n = self.plant.dof
        start = self.trajectory.sample(0.0)
        reading = self.plant.reset(start.q if q0 is None else q0, v0)
        estimator = self.estimator
        pass_wrench = self._pass_wrench
        if estimator is None:
            state = _measured_state(reading, pass_wrench)
        else:
            state = estimator.reset(reading)
        self.controller.reset(state)

        series: dict[str, FloatArray] = {
            name: np.empty((ticks, n))
            for name in (
                "q", "v", "q_measured", "v_measured", "q_estimated", "v_estimated", "q_ref",
                "v_ref", "a_ref", "tau", "tau_applied",
            )
        }  # fmt: skip
        task_series: dict[str, FloatArray] = {
            name: np.full((ticks, width), np.nan)
            for name, width in (
                ("task_position_ref", 3), ("task_rotation_ref", 9), ("wrench", 6),
                ("wrench_measured", 6),
            )
        }  # fmt: skip
        task_p_log, task_r_log = task_series["task_position_ref"], task_series["task_rotation_ref"]
        wrench_log, wrench_m_log = task_series["wrench"], task_series["wrench_measured"]
        t_log = np.empty(ticks)
        compute_time = np.empty(ticks)
        q_log, v_log = series["q"], series["v"]
        qm_log, vm_log = series["q_measured"], series["v_measured"]
        qe_log, ve_log = series["q_estimated"], series["v_estimated"]
        qr_log, vr_log, ar_log = series["q_ref"], series["v_ref"], series["a_ref"]
        tau_log, applied_log = series["tau"], series["tau_applied"]

        plant, controller, trajectory = self.plant, self.controller, self.trajectory
        substeps, period = self.substeps, self.control_period
        clock = time.perf_counter
        wall_start = clock()
        for k in range(ticks):
            t = k * period
            if k > 0:
                if estimator is None:
                    state = _measured_state(reading, pass_wrench)
                else:
                    state = estimator.update(reading)
            ref = trajectory.sample(t)
            tick_start = clock()
            command = controller.compute(state, ref)
            compute_time[k] = clock() - tick_start
            truth = plant.ground_truth()
            t_log[k] = t
            q_log[k] = truth.q
            v_log[k] = truth.v
            qm_log[k] = reading.q
            vm_log[k] = reading.v
            qe_log[k] = state.q
            ve_log[k] = state.v
            qr_log[k] = ref.q
            vr_log[k] = ref.v
            ar_log[k] = ref.a
            tau_log[k] = command.tau
            task = ref.task
            if task is not None:
                task_p_log[k] = task.pose.translation
                task_r_log[k] = task.pose.rotation.ravel()
            if reading.wrench is not None:
                wrench_m_log[k] = reading.wrench
            wrench_log[k] = plant.tool_wrench()
            reading = plant.step(command.tau, substeps)
            applied_log[k] = reading.tau_applied
        wall_time = clock() - wall_start

        info = {
            "controller": type(controller).__name__,
            "plant": type(plant).__name__,
            "estimator": None if estimator is None else type(estimator).__name__,
            "control_period": period,
            "plant_timestep": plant.timestep,
            "duration": ticks * period,
            "wall_time": wall_time,
            "realtime_factor": ticks * period / wall_time if wall_time > 0 else float("inf"),
        }
        info.update(metadata or {})
        # A controller may log its own series (one row per tick) through logged_series().
        logged = getattr(controller, "logged_series", None)
        extras: dict[str, FloatArray] = {}
        if logged is not None:
            extras = {k: np.asarray(v, dtype=float) for k, v in logged().items()}
        arrays: dict[str, Any] = {**series, **task_series}
        return RunLog(t=t_log, compute_time=compute_time, metadata=info, extras=extras, **arrays)


def _measured_state(reading: SensorReading, pass_wrench: bool) -> RobotState:
    wrench = reading.wrench if pass_wrench else None
    return RobotState(t=reading.t, q=reading.q, v=reading.v, wrench=wrench)


def simulate(
    plant: Plant,
    controller: Controller,
    trajectory: Trajectory,
    *,
    duration: float,
    control_period: float = 1e-3,
    estimator: Estimator | None = None,
    q0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
    metadata: dict[str, Any] | None = None,
) -> RunLog:
    """Run ``trajectory → controller → plant`` for ``duration`` [s] and return the log.

    Args:
        plant: The simulated robot.
        controller: The control law.
        trajectory: The joint reference.
        duration: Simulated time [s].
        control_period: Controller period [s], an integer multiple of ``plant.timestep``
            (else ValueError before anything runs).
        estimator: State estimator between the sensors and the controller (e.g. a Kalman
            velocity filter); ``None`` feeds the controller the readings.
        q0: Initial joint positions [rad]; the reference at t = 0 by default.
        v0: Initial joint velocities [rad/s]; zero by default.
        metadata: Extra entries for ``RunLog.metadata``.
    """
    loop = ClosedLoop(
        plant, controller, trajectory, control_period=control_period, estimator=estimator
    )
    return loop.run(duration, q0=q0, v0=v0, metadata=metadata)
