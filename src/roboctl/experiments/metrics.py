"""Standard metrics of a closed-loop run: tracking, settling, force, effort, limits, timing.

One entry point, one vocabulary: :func:`summarize` reads every applicable metric of one
:class:`~roboctl.runtime.run_log.RunLog` into a :class:`Metrics` (units in the field names;
``to_dict()`` for JSON, sweeps and reports; :data:`METRIC_LABELS` for tables). Everything
comes from the log itself — the force target and the contact normal are the task reference's
own ``task_wrench_ref`` / ``task_normal`` series — so the CLI, the comparison, the sweep and
the report can never disagree about a run.

:func:`run_kind` says whether a run is a joint, free-space or contact run,
:func:`ranking_metric` what "better" means for each kind, and :func:`ranked_name` how a
ranking names a run (disclosing an iterative-learning run's rehearsals). :func:`tool_tracking`
gives the tool pose and its error at every tick, shared by the tool metrics and the report's
plots.

Conventions (all on the *true* state the log records, never the measured one):

* Integrals (ITAE, energy) use the trapezoidal rule over the logged tick times ``t``; ITAE
  weights the error by the time since the first tick.
* Joint-error metrics describe joint-space runs; a task-space run's joint reference is only the
  null-space posture, so there they are not applicable (``None``), and the tool ones are.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, fields
from typing import Any, NamedTuple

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


class RunKind(enum.Enum):
    """What a run tracked, which decides the metric it is judged by."""

    JOINT = "joint"
    FREE_SPACE = "free space"
    CONTACT = "contact"


_RANKING_METRICS = {
    RunKind.JOINT: "rms_joint_error_rad",
    RunKind.FREE_SPACE: "rms_tool_position_error_mm",
    RunKind.CONTACT: "rms_force_error_n",
}


def run_kind(log: RunLog) -> RunKind:
    """``CONTACT`` if the task reference carried a contact target, else ``FREE_SPACE`` if the
    run tracked a tool reference, else ``JOINT``."""
    if log.has_contact_target:
        return RunKind.CONTACT
    return RunKind.FREE_SPACE if log.has_task else RunKind.JOINT


def ranking_metric(kind: RunKind) -> str:
    """The :class:`Metrics` field runs of ``kind`` are ranked by (lower is better): RMS joint
    error, RMS tool position error, or RMS force error."""
    return _RANKING_METRICS[kind]


def ranked_name(name: str, metrics: Metrics) -> str:
    """``name`` as a ranking shows it: an iterative-learning run carries its trial number
    (``"ilc (trial 10)"``), so that rehearsing the motion is disclosed beside its score."""
    if metrics.learning_trials is None:
        return name
    return f"{name} (trial {metrics.learning_trials})"


@dataclass(frozen=True, slots=True, kw_only=True)
class Metrics:
    """Every metric of one run; ``None`` where a metric does not apply to it.

    Attributes:
        rms_joint_error_rad: RMS of ``q_ref − q`` over all joints and ticks [rad]
            (joint-space runs only, as every joint metric).
        max_joint_error_rad: Largest ``|q_ref − q|`` of any joint at any tick [rad].
        final_joint_error_rad: Largest ``|q_ref − q|`` of any joint at the last tick [rad].
        itae_joint_error_rad_s2: ``∫ (t − t₀) ‖q_ref − q‖₂ dt`` [rad·s²].
        settling_time_s: Time from the moment the reference becomes constant until every
            moving joint stays within ±2 % of its step (the move from ``q`` at the first tick
            to the final reference) [s]; 0 when every moving joint is already inside that band
            at the tick the reference stops (it tracked the move that closely: a measured
            value, not a missing one); ``inf`` if the log ends unsettled; ``None`` unless
            the reference is step-like (constant over at least the last 10 % of the run after
            a move of at least 1 µrad).
        overshoot_percent: Largest excursion past the final reference in the direction of the
            step, while the reference holds, relative to the step, over moving joints [%]
            (0 when none).
        rms_tool_position_error_mm: RMS tool position error ``‖p_ref − p‖`` [mm] (task-space
            runs, given a model, as every tool metric); at ticks with a contact normal only
            the error across the normal (in the surface plane) counts: the normal direction is
            force-controlled.
        max_tool_position_error_mm: Largest tool position error [mm], same convention.
        final_tool_position_error_mm: Tool position error at the last tick [mm].
        itae_tool_position_error_mm_s2: ``∫ (t − t₀) ‖p_ref − p‖ dt`` [mm·s²].
        rms_tool_orientation_error_deg: RMS of the angle of ``R_ref Rᵀ`` [deg].
        max_tool_orientation_error_deg: Largest such angle [deg].
        itae_tool_orientation_error_deg_s2: ``∫ (t − t₀) angle dt`` [deg·s²].
        rms_force_error_n: RMS of ``f·n − f_ref`` [N] (contact runs), with the true tool force
            ``f``, the log's unit contact normal ``n`` and the per-tick target normal force
            ``f_ref = task_wrench_ref[:3]·n``, over the ticks that have a target from 0.5 s
            after the first contact (``f·n > 0.5 N``) on; over every tick with a target if
            that window is empty (never in contact: the error is the whole target).
        max_force_error_n: Largest ``|f·n − f_ref|`` [N] over the same window.
        max_normal_force_n: Largest normal force ``f·n`` [N] over the ticks with a normal.
        target_force_n: Target normal force ``f_ref`` at the last tick that has one [N].
        rms_velocity_estimate_error_rad_s: RMS of the velocity the controller used minus the
            true velocity [rad/s], when an estimator was in the loop.
        rms_torque_nm: RMS of the applied torque over all joints and ticks [N·m].
        max_abs_torque_nm: Largest applied ``|τ|`` [N·m].
        max_torque_rate_nm_s: Largest ``|Δτ|/Δt`` of the commanded torque, any joint [N·m/s].
        rms_torque_rate_nm_s: RMS of ``Δτ/Δt`` over all joints and tick intervals [N·m/s].
        torque_variation_nm_s: Chattering: total variation of the commanded torque,
            ``Σₖ Σᵢ |τᵢ[k+1] − τᵢ[k]|``, per second of run [N·m/s].
        mechanical_energy_j: ``∫ |τ_appliedᵀ q̇| dt`` [J], the magnitude of the net mechanical
            power the joints deliver, integrated (braking counts as effort too).
        position_limit_ticks: Ticks at which some joint was outside its position limits
            (given a model, as every limit count).
        velocity_limit_ticks: Ticks at which some ``|q̇ᵢ|`` exceeded its velocity limit.
        torque_limit_ticks: Ticks at which some commanded ``|τᵢ|`` exceeded its torque limit
            (the commanded torque: the plant clips the applied one).
        max_torque_limit_fraction: Largest applied ``|τᵢ| / τmax,ᵢ`` over joints and ticks
            [-] (joints without a finite limit left out): 1 means a joint at its limit.
        compute_time_us_p50: Median controller compute time per tick [µs].
        compute_time_us_p99: 99th percentile of the compute time [µs].
        compute_time_us_max: Largest compute time [µs].
        control_period_us: The run's control period (metadata ``control_period``) [µs]; it
            and the two below are ``None`` when the log does not record it.
        compute_overrun_ticks: Ticks whose compute time exceeded the control period.
        compute_exceeds_period: Whether the p99 compute time exceeds the control period: the
            law could not keep this rate on this machine in real time.
        duration_s: Time the run covered: last minus first tick time, plus one control period
            when known (the last command holds for that long) [s].
        steps: Number of control ticks.
        realtime_factor: Run time over wall time (metadata ``realtime_factor``).
        learning_trials: For iterative learning, the trial this log is (metadata ``trial``,
            1 for the first): the law rehearsed the motion that many times.
    """

    rms_joint_error_rad: float | None = None
    max_joint_error_rad: float | None = None
    final_joint_error_rad: float | None = None
    itae_joint_error_rad_s2: float | None = None
    settling_time_s: float | None = None
    overshoot_percent: float | None = None
    rms_tool_position_error_mm: float | None = None
    max_tool_position_error_mm: float | None = None
    final_tool_position_error_mm: float | None = None
    itae_tool_position_error_mm_s2: float | None = None
    rms_tool_orientation_error_deg: float | None = None
    max_tool_orientation_error_deg: float | None = None
    itae_tool_orientation_error_deg_s2: float | None = None
    rms_force_error_n: float | None = None
    max_force_error_n: float | None = None
    max_normal_force_n: float | None = None
    target_force_n: float | None = None
    rms_velocity_estimate_error_rad_s: float | None = None
    rms_torque_nm: float
    max_abs_torque_nm: float
    max_torque_rate_nm_s: float | None = None
    rms_torque_rate_nm_s: float | None = None
    torque_variation_nm_s: float | None = None
    mechanical_energy_j: float
    position_limit_ticks: int | None = None
    velocity_limit_ticks: int | None = None
    torque_limit_ticks: int | None = None
    max_torque_limit_fraction: float | None = None
    compute_time_us_p50: float
    compute_time_us_p99: float
    compute_time_us_max: float
    control_period_us: float | None = None
    compute_overrun_ticks: int | None = None
    compute_exceeds_period: bool | None = None
    duration_s: float
    steps: int
    realtime_factor: float | None = None
    learning_trials: int | None = None

    def to_dict(self) -> dict[str, float | int | bool]:
        """The applicable metrics as a flat ``{name: value}`` dict, ready for ``json.dumps``.

        Values are ``float``, ``int`` (counts) or ``bool`` (flags). Metrics that do not apply
        (``None``) and non-finite values (an unsettled run's ``inf`` settling time) are left
        out: JSON has no infinity.
        """
        result: dict[str, float | int | bool] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None or (isinstance(value, float) and not math.isfinite(value)):
                continue
            result[f.name] = value
        return result


#: A short label with its unit for every :class:`Metrics` field, in field order (tables).
METRIC_LABELS: dict[str, str] = {
    "rms_joint_error_rad": "RMS joint error [rad]",
    "max_joint_error_rad": "max joint error [rad]",
    "final_joint_error_rad": "final joint error [rad]",
    "itae_joint_error_rad_s2": "ITAE joint error [rad·s²]",
    "settling_time_s": "settling time (2 %) [s]",
    "overshoot_percent": "overshoot [%]",
    "rms_tool_position_error_mm": "RMS tool position error [mm]",
    "max_tool_position_error_mm": "max tool position error [mm]",
    "final_tool_position_error_mm": "final tool position error [mm]",
    "itae_tool_position_error_mm_s2": "ITAE tool position error [mm·s²]",
    "rms_tool_orientation_error_deg": "RMS tool orientation error [deg]",
    "max_tool_orientation_error_deg": "max tool orientation error [deg]",
    "itae_tool_orientation_error_deg_s2": "ITAE tool orientation error [deg·s²]",
    "rms_force_error_n": "RMS normal-force error [N]",
    "max_force_error_n": "max normal-force error [N]",
    "max_normal_force_n": "max normal force [N]",
    "target_force_n": "target normal force [N]",
    "rms_velocity_estimate_error_rad_s": "RMS velocity estimate error [rad/s]",
    "rms_torque_nm": "RMS torque [N·m]",
    "max_abs_torque_nm": "max |torque| [N·m]",
    "max_torque_rate_nm_s": "max torque rate [N·m/s]",
    "rms_torque_rate_nm_s": "RMS torque rate [N·m/s]",
    "torque_variation_nm_s": "chattering (torque variation) [N·m/s]",
    "mechanical_energy_j": "mechanical energy [J]",
    "position_limit_ticks": "beyond position limits [ticks]",
    "velocity_limit_ticks": "beyond velocity limits [ticks]",
    "torque_limit_ticks": "beyond torque limits [ticks]",
    "max_torque_limit_fraction": "max |torque| / limit [-]",
    "compute_time_us_p50": "compute time p50 [µs]",
    "compute_time_us_p99": "compute time p99 [µs]",
    "compute_time_us_max": "compute time max [µs]",
    "control_period_us": "control period [µs]",
    "compute_overrun_ticks": "compute over the period [ticks]",
    "compute_exceeds_period": "p99 compute exceeds the period [yes/no]",
    "duration_s": "duration [s]",
    "steps": "control ticks [ticks]",
    "realtime_factor": "real-time factor [×]",
    "learning_trials": "learning trial [trials]",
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


def summarize(log: RunLog, model: RobotModel | None = None) -> Metrics:
    """Every applicable metric of ``log`` (see :class:`Metrics` for each definition).

    Args:
        log: The run; its force target and contact normal are its own task reference's.
        model: The robot model, for the tool pose (tool metrics of task-space runs) and the
            joint limits (limit counts); without it those metrics are ``None``.

    Raises:
        ValueError: If a contact run's log has no finite tool wrench to measure the force by.
        DimensionMismatch: If the model's joint count differs from the log's.
    """
    if model is not None:
        _check_model(log, model)
    kind = run_kind(log)
    values: dict[str, Any] = {}
    if kind is RunKind.JOINT:
        values.update(_joint_error_metrics(log))
        values.update(_step_metrics(log))
    if log.has_task and model is not None:
        values.update(_tool_metrics(log, tool_tracking(log, model)))
    if kind is RunKind.CONTACT:
        values.update(_force_metrics(log))
    if log.metadata.get("estimator") is not None:
        values["rms_velocity_estimate_error_rad_s"] = float(np.sqrt(np.mean(log.velocity_error**2)))
    values.update(_torque_metrics(log))
    if model is not None:
        values.update(_limit_metrics(log, model))
    values.update(_timing_metrics(log))
    return Metrics(**values)


def _check_model(log: RunLog, model: RobotModel) -> None:
    if log.q.shape[1] != model.dof:
        raise DimensionMismatch("log.q", (log.steps, model.dof), log.q.shape)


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
        "final_joint_error_rad": float(np.abs(error[-1]).max()),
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


def _normals(log: RunLog) -> FloatArray:
    """The contact normal per tick, zero where there is none (so projections leave the
    free-space ticks alone)."""
    normal: FloatArray = np.where(np.isfinite(log.task_normal), log.task_normal, 0.0)
    return normal


def _tool_metrics(log: RunLog, tracking: ToolTracking) -> dict[str, float]:
    error = tracking.position_error_m
    normal = _normals(log)
    across = error - np.einsum("ij,ij->i", error, normal)[:, None] * normal
    distance_mm = np.linalg.norm(across, axis=1) * 1e3
    angle_deg = np.degrees(tracking.orientation_error_rad)
    return {
        "rms_tool_position_error_mm": float(np.sqrt(np.mean(distance_mm**2))),
        "max_tool_position_error_mm": float(distance_mm.max()),
        "final_tool_position_error_mm": float(distance_mm[-1]),
        "itae_tool_position_error_mm_s2": _itae(log.t, distance_mm),
        "rms_tool_orientation_error_deg": float(np.sqrt(np.mean(angle_deg**2))),
        "max_tool_orientation_error_deg": float(angle_deg.max()),
        "itae_tool_orientation_error_deg_s2": _itae(log.t, angle_deg),
    }


def _force_metrics(log: RunLog) -> dict[str, float]:
    with_normal = np.isfinite(log.task_normal).all(axis=1)
    if not with_normal.any():
        return {}
    if not np.isfinite(log.wrench[with_normal]).all():
        raise ValueError(
            "the log's tool wrench is not finite; force metrics need a run whose plant "
            "reports the tool wrench"
        )
    # NaN where the reference has no normal (or no wrench): those ticks have no target.
    force = np.einsum("ij,ij->i", log.wrench[:, :3], log.task_normal)
    target = np.einsum("ij,ij->i", log.task_wrench_ref[:, :3], log.task_normal)
    values = {"max_normal_force_n": float(force[with_normal].max())}
    has_target = np.isfinite(target)
    if not has_target.any():  # normal and wrench set at different ticks: nothing to compare
        return values
    touching = np.flatnonzero(force > CONTACT_THRESHOLD_N)  # NaN compares False
    window = has_target.copy()
    if touching.size:
        window &= log.t >= log.t[touching[0]] + FORCE_SETTLE_TIME_S
    if not window.any():
        window = has_target
    error = force[window] - target[window]
    values.update(
        rms_force_error_n=float(np.sqrt(np.mean(error**2))),
        max_force_error_n=float(np.abs(error).max()),
        target_force_n=float(target[has_target][-1]),
    )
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


def _limit_metrics(log: RunLog, model: RobotModel) -> dict[str, float]:
    limits = model.limits
    outside = (log.q < limits.position_min) | (log.q > limits.position_max)
    values: dict[str, float] = {
        "position_limit_ticks": int(outside.any(axis=1).sum()),
        "velocity_limit_ticks": int((np.abs(log.v) > limits.velocity_max).any(axis=1).sum()),
        "torque_limit_ticks": int((np.abs(log.tau) > limits.torque_max).any(axis=1).sum()),
    }
    limited = np.isfinite(limits.torque_max)
    if limited.any():
        fraction = np.abs(log.tau_applied[:, limited]) / limits.torque_max[limited]
        values["max_torque_limit_fraction"] = float(fraction.max())
    return values


def _timing_metrics(log: RunLog) -> dict[str, Any]:
    """Compute time against the control period, and the run's length, rate and trial."""
    compute_s = log.compute_time
    p50, p99 = np.percentile(compute_s, [50, 99])
    span = float(log.t[-1] - log.t[0])
    values: dict[str, Any] = {
        "compute_time_us_p50": float(p50) * 1e6,
        "compute_time_us_p99": float(p99) * 1e6,
        "compute_time_us_max": float(compute_s.max()) * 1e6,
        "duration_s": span,
        "steps": log.steps,
    }
    period = log.metadata.get("control_period")
    if period is not None:
        period = float(period)
        values.update(
            control_period_us=period * 1e6,
            # Compared in seconds, as logged: no rounding through the µs conversion.
            compute_overrun_ticks=int((compute_s > period).sum()),
            compute_exceeds_period=bool(p99 > period),
            duration_s=span + period,
        )
    realtime_factor = log.metadata.get("realtime_factor")
    if realtime_factor is not None:
        values["realtime_factor"] = float(realtime_factor)
    trial = log.metadata.get("trial")
    if trial is not None:
        values["learning_trials"] = int(trial)
    return values
