"""Online, time-optimal, jerk-limited joint motion towards a target that may change (ruckig)."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np
import ruckig

from roboctl._validation import ArrayLike, as_vector, broadcast_vector
from roboctl.capability import Capability
from roboctl.errors import RoboctlError
from roboctl.models.limits import JointLimits
from roboctl.types import FloatArray, JointReference

# How far (in control cycles) a sample time may sit from the grid and still count as on it:
# k·dt computed in floating point is within ~1e-12 cycles of k; anything further is a caller
# sampling off-grid.
_GRID_TOLERANCE_CYCLES = 1e-6
# Numerical slack [rad] on ruckig's position extrema when checking them against the limits.
_POSITION_SLACK = 1e-9


def _describe(indices: Iterable[int]) -> str:
    return ", ".join(str(int(i)) for i in indices)


def _constant_acceleration_extrema(profile: Any, low: float, high: float) -> tuple[float, float]:
    """Widen ``[low, high]`` [rad] by the position extrema inside one joint's
    constant-acceleration phases.

    ruckig's ``Trajectory.position_extrema`` (0.19, ``check_step_for_position_extremum`` in
    profile.hpp) looks for velocity zeros only in phases with non-zero jerk, so it misses the
    turning point ``τ = −v/a`` of a phase at constant acceleration, e.g. braking at
    ``−a_max``. Those phases (pre-trajectory brake included) are scanned here.
    """
    brake = profile.brake
    for phases in (
        zip(brake.t, brake.p, brake.v, brake.a, brake.j, strict=True),
        zip(profile.t, profile.p, profile.v, profile.a, profile.j, strict=False),
    ):
        for duration, p, v, a, jerk in phases:
            if jerk == 0.0 and a != 0.0 and 0.0 < -v / a < duration:
                x = p - 0.5 * v * v / a
                low, high = min(low, x), max(high, x)
    return low, high


class OnlineTrajectory:
    """Time-optimal joint motion within velocity, acceleration and jerk limits, recomputed by
    ruckig from the current state whenever the target changes.

    Each control cycle of ``control_period`` [s], ruckig advances the state ``(q, q̇, q̈)`` along
    the fastest jerk-limited motion to the target ``(q*, q̇*, q̈*)`` with all joints synchronised
    to finish together. :meth:`set_target` may be called at any time, also mid-motion: the new
    motion starts from the current position, velocity and acceleration, so the reference
    stays continuous in all three (acceleration changes by at most ``jerk_max · dt`` per
    cycle). Motion durations are whole numbers of cycles, so the target is reached exactly on
    a cycle.

    This is a stateful, forward-only :class:`~roboctl.trajectories.Trajectory`: ``sample(t)``
    must be called with non-decreasing times on the grid ``t_start + k · control_period``;
    each call advances ruckig by whole cycles up to ``t``. Until the first :meth:`set_target`
    the target is ``q_start`` at rest. After a motion ends at a target with non-zero velocity
    or acceleration, ruckig extrapolates that state (the reference keeps moving): set the next
    target before then.

    Args:
        limits: The robot's joint limits; positions bound the targets and the motion,
            velocity, acceleration and jerk bound the motion unless overridden below.
        q_start: Joint positions [rad] at ``t_start``, within the position limits.
        control_period: Cycle time ``dt`` [s], positive.
        v_start: Joint velocities [rad/s] at ``t_start``; zero if ``None``.
        a_start: Joint accelerations [rad/s²] at ``t_start``; zero if ``None``.
        velocity_max: Velocity limit [rad/s], scalar or per joint, at most the published
            one; ``limits.velocity_max`` if ``None``.
        acceleration_max: Acceleration limit [rad/s²], as above; required where
            ``limits.acceleration_max`` is ``inf``.
        jerk_max: Jerk limit [rad/s³], as above; required where ``limits.jerk_max`` is
            ``inf``.
        t_start: Time [s] of the first cycle.
    """

    #: What the trajectory gives a controller: a joint reference every tick.
    provides: Capability = Capability.JOINT_REFERENCE

    def __init__(
        self,
        limits: JointLimits,
        q_start: ArrayLike,
        control_period: float,
        *,
        v_start: ArrayLike | None = None,
        a_start: ArrayLike | None = None,
        velocity_max: ArrayLike | None = None,
        acceleration_max: ArrayLike | None = None,
        jerk_max: ArrayLike | None = None,
        t_start: float = 0.0,
    ) -> None:
        if not isinstance(limits, JointLimits):
            raise ValueError(
                f"limits must be a JointLimits (e.g. load_robot('panda').limits), "
                f"got {type(limits).__name__}"
            )
        if not (math.isfinite(control_period) and control_period > 0):
            raise ValueError(
                f"control_period must be a positive number of seconds, got {control_period}"
            )
        if not math.isfinite(t_start):
            raise ValueError(f"t_start must be a finite time in seconds, got {t_start}")
        n = limits.dof
        self.limits = limits
        self.velocity_max = self._motion_limit(
            "velocity_max", velocity_max, limits.velocity_max, "rad/s"
        )
        self.acceleration_max = self._motion_limit(
            "acceleration_max", acceleration_max, limits.acceleration_max, "rad/s²"
        )
        self.jerk_max = self._motion_limit("jerk_max", jerk_max, limits.jerk_max, "rad/s³")
        q = as_vector("q_start", q_start, n).copy()
        v = np.zeros(n) if v_start is None else as_vector("v_start", v_start, n).copy()
        a = np.zeros(n) if a_start is None else as_vector("a_start", a_start, n).copy()
        self._check_state("q_start", q, "v_start", v, "a_start", a)
        self._dt = float(control_period)
        self.t_start = float(t_start)

        self._otg = ruckig.Ruckig(n, self._dt)
        self._input = ruckig.InputParameter(n)
        self._output = ruckig.OutputParameter(n)
        self._plan = ruckig.Trajectory(n)
        inp = self._input
        inp.current_position = q.tolist()
        inp.current_velocity = v.tolist()
        inp.current_acceleration = a.tolist()
        inp.max_velocity = self.velocity_max.tolist()
        inp.max_acceleration = self.acceleration_max.tolist()
        inp.max_jerk = self.jerk_max.tolist()
        # Whole-cycle durations: the target state then falls exactly on a sample.
        inp.duration_discretization = ruckig.DurationDiscretization.Discrete
        self._cycle = 0
        self._target_cycle = 0
        self._target_duration = 0.0
        self._last = JointReference(t=self.t_start, q=q, v=v, a=a)
        self.set_target(q)

    def _motion_limit(
        self, name: str, override: ArrayLike | None, published: FloatArray, unit: str
    ) -> FloatArray:
        n = published.size
        if override is None:
            missing = np.flatnonzero(~np.isfinite(published))
            if missing.size:
                raise ValueError(
                    f"the joint limits publish no finite {name} for joints "
                    f"[{_describe(missing)}]; pass {name}=<{unit}, scalar or one per joint> "
                    "to OnlineTrajectory"
                )
            return published.copy()
        value = broadcast_vector(name, override, n).copy()
        if (value <= 0).any():
            raise ValueError(f"{name} must be positive [{unit}], got {value.tolist()}")
        above = np.flatnonzero(value > published)
        if above.size:
            raise ValueError(
                f"{name} exceeds the published limit for joints [{_describe(above)}] "
                f"({value[above].tolist()} > {published[above].tolist()} {unit}); pass at "
                "most the published limits"
            )
        return value

    def _check_state(
        self, q_name: str, q: FloatArray, v_name: str, v: FloatArray, a_name: str, a: FloatArray
    ) -> None:
        lo, hi = self.limits.position_min, self.limits.position_max
        outside = np.flatnonzero((q < lo) | (q > hi))
        if outside.size:
            j = int(outside[0])
            raise ValueError(
                f"{q_name}[{j}] = {q[j]} rad is outside joint {j}'s position limits "
                f"[{lo[j]}, {hi[j]}] rad; choose joint positions inside the limits"
            )
        for name, value, bound, unit in (
            (v_name, v, self.velocity_max, "rad/s"),
            (a_name, a, self.acceleration_max, "rad/s²"),
        ):
            over = np.flatnonzero(np.abs(value) > bound)
            if over.size:
                j = int(over[0])
                raise ValueError(
                    f"|{name}[{j}]| = {abs(value[j])} {unit} exceeds the limit {bound[j]} "
                    f"{unit}; choose a state within the limits"
                )

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.limits.dof

    @property
    def control_period(self) -> float:
        """Cycle time [s]."""
        return self._dt

    @property
    def target_duration(self) -> float:
        """Duration [s] ruckig reports for the motion to the current target, counted from the
        cycle at which that target was set."""
        return self._target_duration

    @property
    def duration(self) -> float:
        """Time [s] at which the motion reaches the current target (the cycle the target was
        set plus :attr:`target_duration`)."""
        return self.t_start + self._target_cycle * self._dt + self._target_duration

    @property
    def target(self) -> JointReference:
        """The current target state ``(q*, q̇*, q̈*)``, stamped with the time it is reached."""
        inp = self._input
        return JointReference(
            t=self.duration,
            q=np.array(inp.target_position),
            v=np.array(inp.target_velocity),
            a=np.array(inp.target_acceleration),
        )

    def set_target(
        self, q: ArrayLike, v: ArrayLike | None = None, a: ArrayLike | None = None
    ) -> None:
        """Head for joint positions ``q`` [rad] (within the position limits), arriving with
        velocities ``v`` [rad/s] and accelerations ``a`` [rad/s²] (zero if ``None``).

        The new motion starts from the state at the last sampled cycle.

        Raises:
            DimensionMismatch: If a vector has the wrong length.
            ValueError: If the target is outside the limits, or the motion to it from the
                current state would leave the position limits (possible when re-targeting
                while moving fast towards a limit).
        """
        n = self.dof
        q_target = as_vector("q", q, n)
        v_target = np.zeros(n) if v is None else as_vector("v", v, n)
        a_target = np.zeros(n) if a is None else as_vector("a", a, n)
        self._check_state("target q", q_target, "target v", v_target, "target a", a_target)
        inp = self._input
        previous = (inp.target_position, inp.target_velocity, inp.target_acceleration)
        inp.target_position = q_target.tolist()
        inp.target_velocity = v_target.tolist()
        inp.target_acceleration = a_target.tolist()
        try:
            result = self._otg.calculate(inp, self._plan)
            if result.value < 0:
                raise ValueError(
                    f"ruckig found no motion to this target ({result.name}); choose a target "
                    "velocity and acceleration that can be held within the limits"
                )
            self._check_extrema()
        except ValueError:
            inp.target_position, inp.target_velocity, inp.target_acceleration = previous
            raise
        self._target_cycle = self._cycle
        self._target_duration = float(self._plan.duration)

    def _check_extrema(self) -> None:
        lo, hi = self.limits.position_min, self.limits.position_max
        plan = self._plan
        for j, (bound, profile) in enumerate(
            zip(plan.position_extrema, plan.profiles[0], strict=True)
        ):
            low, high = _constant_acceleration_extrema(profile, bound.min, bound.max)
            if low < lo[j] - _POSITION_SLACK or high > hi[j] + _POSITION_SLACK:
                raise ValueError(
                    f"the motion to this target would take joint {j} to "
                    f"[{low:.4f}, {high:.4f}] rad, outside its limits "
                    f"[{lo[j]}, {hi[j]}] rad (it cannot brake in time); set the target later "
                    "or one further from the limit"
                )

    def sample(self, t: float) -> JointReference:
        """Advance by whole control cycles up to ``t`` [s] and return the state there.

        Raises:
            ValueError: If ``t`` is off the grid ``t_start + k · control_period`` or earlier
                than the last sampled time.
        """
        cycles = (t - self.t_start) / self._dt
        k = round(cycles)
        if abs(cycles - k) > _GRID_TOLERANCE_CYCLES:
            raise ValueError(
                f"t = {t} s is not on the control grid t_start + k·{self._dt} s "
                f"(t_start = {self.t_start} s); sample once per control cycle"
            )
        if k <= self._cycle:
            if k < self._cycle:
                raise ValueError(
                    f"t = {t} s is before the last sampled time {self._last.t} s; "
                    "OnlineTrajectory only moves forward, sample non-decreasing times"
                )
            return self._last
        otg, inp, out = self._otg, self._input, self._output
        while self._cycle < k:
            result = otg.update(inp, out)
            if result.value < 0:
                raise RoboctlError(
                    f"ruckig failed at t = {self.t_start + self._cycle * self._dt} s "
                    f"({result.name}); set a target within the limits"
                )
            out.pass_to_input(inp)
            self._cycle += 1
        self._last = JointReference(
            t=t,
            q=np.array(inp.current_position),
            v=np.array(inp.current_velocity),
            a=np.array(inp.current_acceleration),
        )
        return self._last
