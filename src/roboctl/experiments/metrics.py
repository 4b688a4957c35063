"""Standard metrics of a closed-loop run: tracking, settling, force, effort, limits, timing.

Three entry points:

* :func:`compute_metrics` — every metric of one :class:`~roboctl.runtime.run_log.RunLog` as a
  :class:`Metrics` (units in the field names; ``to_dict()`` for JSON and reports);
* :func:`summarize` — the CLI's headline :class:`RunSummary`;
* :func:`task_summary` — the CLI's task-space :class:`TaskSummary`.

:func:`tool_tracking` gives the tool pose and its error at every tick, shared by the
Cartesian metrics and the report's plots.

Conventions (all on the *true* state the log records, never the measured one):

* Integrals (ITAE, energy) use the trapezoidal rule over the logged tick times ``t``; ITAE
  weights the error by the time since the first tick.
* Joint-error metrics describe joint-space runs; a task-space run's joint reference is only the
  null-space posture, so there they are not applicable (``None``), and the Cartesian ones are.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import NamedTuple

import numpy as np

from roboctl.errors import DimensionMismatch
from roboctl.models.robot_model import RobotModel
from roboctl.runtime.run_log import RunLog
from roboctl.types import FloatArray

#: Half-width of the settling band, as a fraction of the step size (the classical 2 % band).
SETTLING_BAND = 0.02
#: A reference counts as constant when it stays within this distance [rad] of its final value.
HOLD_TOLERANCE_RAD = 1e-8
#: A run is step-like only if its reference holds for at least this fraction of the run.
MIN_HOLD_FRACTION = 0.1
#: Joints whose move is below this fraction of the largest joint move are left out of settling
#: and overshoot: a 2 % band around a negligible move is tighter than friction and encoders.
MIN_STEP_FRACTION = 0.01
#: Smallest joint move [rad] that counts as a step at all.
MIN_STEP_RAD = 1e-6
#: Normal force [N] that counts as contact.
CONTACT_THRESHOLD_N = 0.5
#: Force errors are measured from this long [s] after first contact (the impact transient of a
#: stiff surface is the approach, not force regulation).
FORCE_SETTLE_TIME_S = 0.5


@dataclass(frozen=True, slots=True, kw_only=True)
class Metrics:
    """Every metric of one run; ``None`` where a metric does not apply to it.

    Attributes:
        rms_joint_error_rad: RMS of ``q_ref − q`` over all joints and ticks [rad]
            (joint-space runs).
        max_joint_error_rad: Largest ``|q_ref − q|`` of any joint at any tick [rad].
        itae_joint_error_rad_s2: ``∫ (t − t₀) ‖q_ref − q‖₂ dt`` [rad·s²].
        settling_time_s: Time from the moment the reference becomes constant until every
            moving joint stays within ±2 % of its step (the move from ``q`` at the first tick
            to the final reference) [s]; ``inf`` if the log ends unsettled; ``None`` unless
            the reference is step-like (constant over at least the last 10 % of the run after
            a move of at least 1 µrad).
        overshoot_percent: Largest excursion past the final reference in the direction of the
            step, while the reference holds, relative to the step, over moving joints [%]
            (0 when none).
        rms_position_error_mm: RMS tool position error ``‖p_ref − p‖`` [mm] (task-space runs,
            with a model); with a surface normal, only the error along the surface counts.
        max_position_error_mm: Largest tool position error [mm], same convention.
        itae_position_error_mm_s2: ``∫ (t − t₀) ‖p_ref − p‖ dt`` [mm·s²].
        rms_orientation_error_deg: RMS of the angle of ``R_ref Rᵀ`` [deg].
        max_orientation_error_deg: Largest such angle [deg].
        itae_orientation_error_deg_s2: ``∫ (t − t₀) angle dt`` [deg·s²].
        rms_force_error_n: RMS of ``f·n − target`` [N] (true tool force ``f``, unit surface
            normal ``n``), from 0.5 s after the first contact (``f·n > 0.5 N``) on, or over the
            whole run if that window is empty (no contact: the error is the whole target).
        max_force_error_n: Largest ``|f·n − target|`` [N] over the same window.
        max_normal_force_n: Largest normal force ``f·n`` [N] over the run (given a normal).
        rms_torque_nm: RMS of the applied torque over all joints and ticks [N·m].
        max_abs_torque_nm: Largest applied ``|τ|`` [N·m].
        max_torque_rate_nm_s: Largest ``|Δτ|/Δt`` of the commanded torque, any joint [N·m/s].
        rms_torque_rate_nm_s: RMS of ``Δτ/Δt`` over all joints and tick intervals [N·m/s].
        torque_variation_nm_s: Chattering: total variation of the commanded torque,
            ``Σₖ Σᵢ |τᵢ[k+1] − τᵢ[k]|``, per second of run [N·m/s].
        mechanical_energy_j: ``∫ |τ_appliedᵀ q̇| dt`` [J], the magnitude of the net mechanical
            power the joints deliver, integrated (braking counts as effort too).
        position_limit_ticks: Ticks at which some joint was outside its position limits
            (given a model).
        velocity_limit_ticks: Ticks at which some ``|q̇ᵢ|`` exceeded its velocity limit.
        torque_limit_ticks: Ticks at which some commanded ``|τᵢ|`` exceeded its torque limit
            (the commanded torque: the plant clips the applied one).
        compute_time_p50_us: Median controller compute time per tick [µs].
        compute_time_p99_us: 99th percentile of the compute time [µs].
        compute_time_max_us: Largest compute time [µs].
    """

    rms_joint_error_rad: float | None = None
    max_joint_error_rad: float | None = None
    itae_joint_error_rad_s2: float | None = None
    settling_time_s: float | None = None
    overshoot_percent: float | None = None
    rms_position_error_mm: float | None = None
    max_position_error_mm: float | None = None
    itae_position_error_mm_s2: float | None = None
    rms_orientation_error_deg: float | None = None
    max_orientation_error_deg: float | None = None
    itae_orientation_error_deg_s2: float | None = None
    rms_force_error_n: float | None = None
    max_force_error_n: float | None = None
    max_normal_force_n: float | None = None
    rms_torque_nm: float
    max_abs_torque_nm: float
    max_torque_rate_nm_s: float | None = None
    rms_torque_rate_nm_s: float | None = None
    torque_variation_nm_s: float | None = None
    mechanical_energy_j: float
    position_limit_ticks: int | None = None
    velocity_limit_ticks: int | None = None
    torque_limit_ticks: int | None = None
    compute_time_p50_us: float
    compute_time_p99_us: float
    compute_time_max_us: float

    def to_dict(self) -> dict[str, float]:
        """The applicable metrics as a flat ``{name: float}`` dict, ready for ``json.dumps``.

        Metrics that do not apply (``None``) and non-finite values (an unsettled run's
        ``inf`` settling time) are left out: JSON has no infinity.
        """
        return {
            name: float(value)
            for name, value in asdict(self).items()
            if value is not None and math.isfinite(value)
        }


class ToolTracking(NamedTuple):
    """The tool's pose and its error at every tick of a task-space run (true state).

    Attributes:
        position_m: Tool position [m], world, (N, 3).
        position_error_m: ``p_ref − p`` [m], world, (N, 3).
        orientation_error_rad: Angle of ``R_ref Rᵀ`` [rad], (N,), in [0, π].
    """

    position_m: FloatArray
    position_error_m: FloatArray
    orientation_error_rad: FloatArray


def tool_tracking(log: RunLog, model: RobotModel) -> ToolTracking:
    """Tool pose (``model.frame_pose`` at each logged true ``q``) and its error to the task
    reference.

    Raises:
        ValueError: If the log has no task reference.
        DimensionMismatch: If the model has another number of joints than the log.
    """
    if not log.has_task:
        raise ValueError(
            "the run tracked no tool reference; Cartesian metrics need a task-space run"
        )
    _check_model(log, model)
    steps = log.steps
    positions = np.empty((steps, 3))
    rotations = np.empty((steps, 3, 3))
    for k, q in enumerate(log.q):
        pose = model.frame_pose(q)
        positions[k] = pose.translation
        rotations[k] = pose.rotation
    desired = log.task_rotation_ref.reshape(steps, 3, 3)
    relative = desired @ rotations.transpose(0, 2, 1)  # R_ref Rᵀ, world frame
    # angle = atan2(|axis·sin|, cos): accurate near 0 and π, where arccos of the trace is not.
    skew = relative - relative.transpose(0, 2, 1)
    sine = 0.5 * np.linalg.norm(skew[:, [2, 0, 1], [1, 2, 0]], axis=1)
    cosine = 0.5 * (np.trace(relative, axis1=1, axis2=2) - 1.0)
    angles = np.arctan2(sine, cosine)
    return ToolTracking(
        position_m=positions,
        position_error_m=log.task_position_ref - positions,
        orientation_error_rad=angles,
    )


def compute_metrics(
    log: RunLog,
    model: RobotModel | None = None,
    *,
    target_force: float | None = None,
    surface_normal: FloatArray | None = None,
) -> Metrics:
    """Every applicable metric of ``log`` (see :class:`Metrics` for each definition).

    Args:
        log: The run.
        model: The robot model, for the tool pose (Cartesian metrics of task-space runs) and
            the joint limits (limit counts); without it those metrics are ``None``.
        target_force: Desired normal contact force [N] (≥ 0); enables the force errors and
            needs ``surface_normal``.
        surface_normal: Contact surface normal (world, pointing out of the surface, any
            length); enables the normal force, and restricts the Cartesian position error
            to the surface plane (the normal direction is force-controlled).

    Raises:
        ValueError: On a target force without a surface normal, a negative or non-finite
            target, a zero or non-finite normal, or force metrics on a log without a wrench.
        DimensionMismatch: If the model's joint count differs from the log's.
    """
    normal = _unit_normal(surface_normal)
    if target_force is not None:
        if not (math.isfinite(target_force) and target_force >= 0):
            raise ValueError(f"target_force must be a finite force ≥ 0 [N], got {target_force}")
        if normal is None:
            raise ValueError(
                "target_force needs surface_normal, the world direction the contact force "
                "pushes the tool (e.g. [0, 0, 1] for a table below it)"
            )
    if model is not None:
        _check_model(log, model)

    values: dict[str, float | int | None] = {}
    if not log.has_task:
        values.update(_joint_error_metrics(log))
        values.update(_step_metrics(log))
    elif model is not None:
        values.update(_cartesian_metrics(log, tool_tracking(log, model), normal))
    if normal is not None:
        values.update(_force_metrics(log, normal, target_force))
    values.update(_torque_metrics(log))
    if model is not None:
        values.update(_limit_metrics(log, model))
    compute_us = log.compute_time * 1e6
    p50, p99 = np.percentile(compute_us, [50, 99])
    values.update(
        compute_time_p50_us=float(p50),
        compute_time_p99_us=float(p99),
        compute_time_max_us=float(compute_us.max()),
    )
    return Metrics(**values)  # type: ignore[arg-type]  # keys are Metrics' fields


def _check_model(log: RunLog, model: RobotModel) -> None:
    if log.q.shape[1] != model.dof:
        raise DimensionMismatch("log.q", (log.steps, model.dof), log.q.shape)


def _unit_normal(surface_normal: FloatArray | None) -> FloatArray | None:
    if surface_normal is None:
        return None
    normal = np.asarray(surface_normal, dtype=float)
    if normal.shape != (3,):
        raise DimensionMismatch("surface_normal", (3,), normal.shape)
    norm = float(np.linalg.norm(normal))
    if not (math.isfinite(norm) and norm > 0):
        raise ValueError(
            f"surface_normal must be a finite non-zero 3-vector (world), got {normal.tolist()}"
        )
    result: FloatArray = normal / norm
    return result


def _integral(values: FloatArray, t: FloatArray) -> float:
    # The trapezoidal rule, by hand: np.trapezoid needs NumPy 2, np.trapz is gone from it.
    return float(0.5 * np.sum((values[1:] + values[:-1]) * np.diff(t)))


def _itae(t: FloatArray, magnitude: FloatArray) -> float:
    return _integral((t - t[0]) * magnitude, t)


def _joint_error_metrics(log: RunLog) -> dict[str, float]:
    error = log.joint_error
    return {
        "rms_joint_error_rad": float(np.sqrt(np.mean(error**2))),
        "max_joint_error_rad": float(np.abs(error).max()),
        "itae_joint_error_rad_s2": _itae(log.t, np.linalg.norm(error, axis=1)),
    }


def _step_metrics(log: RunLog) -> dict[str, float]:
    """Settling time and overshoot, if the reference is step-like (else nothing)."""
    final = log.q_ref[-1]
    moving = np.flatnonzero((np.abs(log.q_ref - final) > HOLD_TOLERANCE_RAD).any(axis=1))
    hold = int(moving[-1]) + 1 if moving.size else 0
    t = log.t
    if hold >= log.steps or t[-1] - t[hold] < MIN_HOLD_FRACTION * (t[-1] - t[0]):
        return {}
    step = final - log.q[0]
    largest = float(np.abs(step).max())
    if largest < MIN_STEP_RAD:
        return {}
    joints = np.flatnonzero(np.abs(step) >= max(MIN_STEP_RAD, MIN_STEP_FRACTION * largest))
    step = step[joints]
    held = log.q[hold:, joints]
    outside = np.abs(held - final[joints]) > SETTLING_BAND * np.abs(step)
    outside_ticks = np.flatnonzero(outside.any(axis=1))
    if not outside_ticks.size:
        settling = 0.0
    elif outside_ticks[-1] == held.shape[0] - 1:
        settling = math.inf
    else:
        settling = float(t[hold + outside_ticks[-1] + 1] - t[hold])
    beyond = (held - final[joints]) * np.sign(step) / np.abs(step)
    return {
        "settling_time_s": settling,
        "overshoot_percent": 100.0 * max(0.0, float(beyond.max())),
    }


def _cartesian_metrics(
    log: RunLog, tracking: ToolTracking, normal: FloatArray | None
) -> dict[str, float]:
    error = tracking.position_error_m
    if normal is not None:
        error = error - np.outer(error @ normal, normal)
    distance_mm = np.linalg.norm(error, axis=1) * 1e3
    angle_deg = np.degrees(tracking.orientation_error_rad)
    return {
        "rms_position_error_mm": float(np.sqrt(np.mean(distance_mm**2))),
        "max_position_error_mm": float(distance_mm.max()),
        "itae_position_error_mm_s2": _itae(log.t, distance_mm),
        "rms_orientation_error_deg": float(np.sqrt(np.mean(angle_deg**2))),
        "max_orientation_error_deg": float(angle_deg.max()),
        "itae_orientation_error_deg_s2": _itae(log.t, angle_deg),
    }


def _force_metrics(log: RunLog, normal: FloatArray, target_force: float | None) -> dict[str, float]:
    force = log.wrench[:, :3] @ normal
    if not np.isfinite(force).all():
        raise ValueError(
            "the log's tool wrench is not finite; force metrics need a run whose plant "
            "reports the tool wrench"
        )
    values = {"max_normal_force_n": float(force.max())}
    if target_force is None:
        return values
    touching = np.flatnonzero(force > CONTACT_THRESHOLD_N)
    window = np.zeros(log.steps, dtype=bool)
    if touching.size:
        window = log.t >= log.t[touching[0]] + FORCE_SETTLE_TIME_S
    if not window.any():
        window[:] = True
    error = force[window] - target_force
    values["rms_force_error_n"] = float(np.sqrt(np.mean(error**2)))
    values["max_force_error_n"] = float(np.abs(error).max())
    return values


def _torque_metrics(log: RunLog) -> dict[str, float]:
    applied = log.tau_applied
    power = np.abs(np.einsum("ij,ij->i", applied, log.v))
    values = {
        "rms_torque_nm": float(np.sqrt(np.mean(applied**2))),
        "max_abs_torque_nm": float(np.abs(applied).max()),
        "mechanical_energy_j": _integral(power, log.t),
    }
    if log.steps >= 2:
        change = np.diff(log.tau, axis=0)
        rate = change / np.diff(log.t)[:, None]
        values.update(
            max_torque_rate_nm_s=float(np.abs(rate).max()),
            rms_torque_rate_nm_s=float(np.sqrt(np.mean(rate**2))),
            torque_variation_nm_s=float(np.abs(change).sum() / (log.t[-1] - log.t[0])),
        )
    return values


def _limit_metrics(log: RunLog, model: RobotModel) -> dict[str, int]:
    limits = model.limits
    outside = (log.q < limits.position_min) | (log.q > limits.position_max)
    return {
        "position_limit_ticks": int(outside.any(axis=1).sum()),
        "velocity_limit_ticks": int((np.abs(log.v) > limits.velocity_max).any(axis=1).sum()),
        "torque_limit_ticks": int((np.abs(log.tau) > limits.torque_max).any(axis=1).sum()),
    }


class RunSummary(NamedTuple):
    """Headline numbers of one run.

    Attributes:
        rms_joint_error_rad: RMS of ``q_ref − q`` over all joints and ticks [rad].
        max_joint_error_rad: Largest ``|q_ref − q|`` of any joint at any tick [rad].
        final_joint_error_rad: Largest ``|q_ref − q|`` at the last tick [rad].
        max_abs_torque_nm: Largest applied ``|τ|`` [N·m].
        compute_us_p50: Median controller compute time per tick [µs].
        compute_us_p99: 99th percentile of the compute time [µs].
        realtime_factor: Simulated time over wall time, logging included.
        steps: Number of control ticks.
        rms_velocity_error_rad_s: RMS of estimated minus true joint velocity [rad/s] when an
            estimator was in the loop, else ``None``.
    """

    rms_joint_error_rad: float
    max_joint_error_rad: float
    final_joint_error_rad: float
    max_abs_torque_nm: float
    compute_us_p50: float
    compute_us_p99: float
    realtime_factor: float
    steps: int
    rms_velocity_error_rad_s: float | None = None


def summarize(log: RunLog) -> RunSummary:
    """The :class:`RunSummary` of ``log`` (errors on the true state)."""
    error = log.joint_error
    compute_us = log.compute_time * 1e6
    return RunSummary(
        rms_joint_error_rad=float(np.sqrt(np.mean(error**2))),
        max_joint_error_rad=float(np.abs(error).max()),
        final_joint_error_rad=float(np.abs(error[-1]).max()),
        max_abs_torque_nm=float(np.abs(log.tau_applied).max()),
        compute_us_p50=float(np.percentile(compute_us, 50)),
        compute_us_p99=float(np.percentile(compute_us, 99)),
        realtime_factor=float(log.metadata.get("realtime_factor", float("nan"))),
        steps=log.steps,
        rms_velocity_error_rad_s=(
            None
            if log.metadata.get("estimator") is None
            else float(np.sqrt(np.mean(log.velocity_error**2)))
        ),
    )


class TaskSummary(NamedTuple):
    """Task-space metrics of a run.

    Attributes:
        rms_cartesian_error_mm: RMS tool position error [mm] (across the surface normal for
            contact tasks, where the normal is force-controlled).
        max_cartesian_error_mm: Largest tool position error [mm], same convention.
        rms_orientation_error_deg: RMS tool orientation error [deg] (angle of R_d Rᵀ).
        rms_force_error_n: RMS normal-force error [N] from 0.5 s after first contact; ``None``
            for free-space tasks.
        max_force_n: Largest normal contact force [N]; ``None`` for free-space tasks.
    """

    rms_cartesian_error_mm: float
    max_cartesian_error_mm: float
    rms_orientation_error_deg: float
    rms_force_error_n: float | None = None
    max_force_n: float | None = None


def task_summary(
    log: RunLog,
    model: RobotModel,
    *,
    normal: np.ndarray | None = None,
    target_force: float | None = None,
    contact_threshold: float = 0.5,
) -> TaskSummary:
    """Cartesian (and, given a surface ``normal``, force) metrics of a task-space run.

    Args:
        log: The run log (with a task reference).
        model: The robot model, for the tool pose at each logged (true) configuration.
        normal: Surface normal (world) for contact tasks.
        target_force: Desired normal force [N] for contact tasks.
        contact_threshold: Normal force [N] that counts as contact.
    """
    tracking = tool_tracking(log, model)
    error = tracking.position_error_m
    rms_force = max_force = None
    if normal is not None:
        n = normal / np.linalg.norm(normal)
        error = error - np.outer(error @ n, n)
        force = log.wrench[:, :3] @ n
        max_force = float(force.max())
        if target_force is not None:
            touching = np.flatnonzero(force > contact_threshold)
            if touching.size:
                settled = log.t >= log.t[touching[0]] + FORCE_SETTLE_TIME_S
                if settled.any():
                    rms_force = float(np.sqrt(np.mean((force[settled] - target_force) ** 2)))
    distance = np.linalg.norm(error, axis=1) * 1e3
    angles = tracking.orientation_error_rad
    return TaskSummary(
        rms_cartesian_error_mm=float(np.sqrt(np.mean(distance**2))),
        max_cartesian_error_mm=float(distance.max()),
        rms_orientation_error_deg=float(np.degrees(np.sqrt(np.mean(angles**2)))),
        rms_force_error_n=rms_force,
        max_force_n=max_force,
    )
