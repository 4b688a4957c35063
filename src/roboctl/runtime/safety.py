"""SafetyController: the safety layer, wrapped around any controller."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Mapping

import numpy as np

from roboctl._numba import kernel
from roboctl.controllers.controller import Capability, Controller, ReportsDiagnostics
from roboctl.errors import DimensionMismatch, NonFiniteValue
from roboctl.models.robot_model import RobotModel
from roboctl.plants.plant import Brakes
from roboctl.runtime.safety_events import SafetyState, SafetyTrip, TripSource
from roboctl.runtime.safety_limits import SafetyLimits
from roboctl.types import FloatArray, JointReference, Reference, RobotState, TorqueCommand

logger = logging.getLogger(__name__)


class SafetyController:
    """Guards every torque the wrapped controller asks for; a Controller itself.

    Each tick, while ``ARMED``:

    1. **Sensor watchdog**: a reading no newer than the last one (same ``state.t``) for
       ``limits.stale_sensor_ticks`` ticks in a row trips.
    2. **State guard**: NaN/inf in ``q``, ``v`` or the reference trips; a joint at its hard
       position limit or beyond its velocity limit trips; inside the ``position_margin`` band
       a virtual wall adds a repulsive torque. With ``state.wrench`` present (the wrapped
       controller requires ``FT_SENSOR``), a tool force or moment beyond ``force_max`` /
       ``moment_max`` (or non-finite) trips.
    3. **Command guard**: the wrapped controller raising, returning anything but an
       ``(n,)`` array, or returning NaN/inf trips; with a ``compute_deadline``, overrunning it
       ``overrun_ticks`` times in a row trips (each overrun is counted in :attr:`overruns`).
    4. **Limiter**: every torque that leaves the layer — in every state — is saturated to
       ``±torque_max`` and rate-limited to ``torque_rate_max · control_period`` per tick.

    A trip records a :class:`SafetyTrip`, logs a warning and switches to ``HOLDING``, a
    controlled stop: ``τ = g(q̂) − D q̂̇``, the wrapped controller no longer called. ``(q̂, q̂̇)``
    is the reading while readings are trustworthy (new and finite). When they are not — a
    frozen sensor, NaN — the hold does not act on them: it dead-reckons from the last good
    reading with the model and the torque it applied, ``q̂̇⁺ = q̂̇ + h·FD(q̂, q̂̇, τ)``,
    ``q̂⁺ = q̂ + h q̂̇⁺`` (``h`` the control period), so the damping acts on a velocity that
    decays as the real arm's does and gravity is compensated where the arm is, not where it
    was. (Acting on a frozen reading instead pushes with a constant ``−D q̂̇``: the arm
    accelerated while "holding".) Open loop, that hold is only as good as the model (a gravity
    error grows about an unstable balance), so blind the layer stops as soon as every predicted
    speed is below ``brake_speed`` or after ``blind_hold_ticks``. After ``hold_ticks`` ticks
    (with trustworthy readings) the layer goes
    to ``STOPPED``: with brakes bound (:meth:`bind_brakes`, which the engine does for a plant
    that has them) it engages them and ramps the torque to zero at the rate limit; without
    brakes the hold goes on, since zero torque would drop the arm. Only :meth:`recover` or
    :meth:`reset` re-arm it; faults the loop sees (a lost robot link, an executor overrun)
    are reported through :meth:`trip`. A NaN torque never leaves the layer.

    At ``reset`` the rate limiter starts from ``g(q)`` (saturated): the torque that holds the
    arm where it is, as a robot releasing its brakes under gravity compensation does.

    Args:
        inner: The controller to guard; ``requires`` is the instance's ``inner.requires``.
        model: The robot model (for the safe hold's gravity term).
        limits: Bounds to enforce; ``SafetyLimits.from_model(model)`` (at
            ``control_period``) by default.
        control_period: Tick period [s] the torque-rate limit is applied over.
        clock: Wall clock [s] timing ``compute`` against the deadline.

    Raises:
        DimensionMismatch: If ``inner``, ``model`` and ``limits`` disagree on the joints.
        ValueError: If ``control_period`` is not a positive number of seconds.
    """

    def __init__(
        self,
        inner: Controller,
        model: RobotModel,
        limits: SafetyLimits | None = None,
        *,
        control_period: float = 1e-3,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        if not isinstance(inner, Controller):
            raise TypeError(f"inner must be a Controller, got {type(inner).__name__}")
        if inner.dof != model.dof:
            raise DimensionMismatch("inner controller joints", (model.dof,), (inner.dof,))
        if not (math.isfinite(control_period) and control_period > 0):
            raise ValueError(
                f"control_period must be a positive number of seconds, got {control_period}"
            )
        if limits is None:
            limits = SafetyLimits.from_model(model, control_period=control_period)
        if limits.dof != model.dof:
            raise DimensionMismatch("safety limits", (model.dof,), (limits.dof,))
        self.inner = inner
        self.model = model
        self.limits = limits
        self.control_period = float(control_period)
        # A wrapper needs what its part needs (and a model, which it is given).
        self.requires = inner.requires | Capability.MODEL
        self._clock = clock
        n = model.dof
        self._shape = (n,)
        self._tau_max = limits.torque_max
        self._neg_tau_max = -limits.torque_max
        self._delta_max = limits.torque_rate_max * self.control_period
        self._rate_limited = bool(np.isfinite(self._delta_max).any())
        margin = limits.position_margin
        self._hard_lo, self._hard_hi = limits.position_min, limits.position_max
        self._soft_lo_array = limits.position_min + margin
        self._soft_hi_array = limits.position_max - margin
        # Rows: soft position bounds [rad], then speed bounds [rad/s] (the state checks').
        self._bounds = np.array(
            [self._soft_lo_array, self._soft_hi_array, -limits.velocity_max, limits.velocity_max]
        )
        self._force_max_sq = limits.force_max**2
        self._moment_max_sq = limits.moment_max**2
        self._check_wrench = math.isfinite(limits.force_max) or math.isfinite(limits.moment_max)
        self._timed = math.isfinite(limits.compute_deadline)
        self._zero = np.zeros(n)
        self._mode = SafetyState.ARMED
        self._trips: list[SafetyTrip] = []
        self._last_tau: FloatArray = self._zero
        # A kernel's first call in a process loads its machine code: here, not in a tick.
        _limit_into(self._zero, self._zero, self._delta_max, self._tau_max, True, np.empty(n))
        _state_checks(self._zero, self._zero, self._bounds, self._zero, self._zero, self._zero)
        self._last_q: FloatArray = model.home.copy()
        self._last_v: FloatArray = self._zero
        self._last_t = -math.inf
        self._tick = 0
        self._stale = 0
        self._overrun_streak = 0
        self._hold_count = 0
        self._pending: tuple[TripSource, str] = (TripSource.EXTERNAL, "")
        # The hold's state: the last trusted reading's time, and the state it acts on.
        self._good_t = -math.inf
        self._good_tick = 0
        self._hold_q: FloatArray = self._last_q
        self._hold_v: FloatArray = self._zero
        self._hold_tick = 0
        self._brakes: Brakes | None = None
        self.brakes_engaged_tick: int | None = None
        """Tick (since ``reset``) at which this layer engaged the brakes; ``None`` if not."""
        self.overruns = 0
        """Ticks whose ``compute`` overran ``limits.compute_deadline`` since ``reset``."""

    # ------------------------------------------------------------------------- protocol

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.model.dof

    @property
    def mode(self) -> SafetyState:
        """Where the state machine is (ARMED, HOLDING, STOPPED)."""
        return self._mode

    @property
    def trips(self) -> tuple[SafetyTrip, ...]:
        """Every trip since ``reset``, oldest first."""
        return tuple(self._trips)

    @property
    def brakes(self) -> Brakes | None:
        """The brakes ``STOPPED`` engages (see :meth:`bind_brakes`)."""
        return self._brakes

    def bind_brakes(self, brakes: Brakes | None) -> None:
        """Give the layer the plant's brakes: ``STOPPED`` engages them (and :meth:`recover`
        releases them); ``None``: no brakes, the stopped layer keeps holding the arm."""
        if brakes is not None and not isinstance(brakes, Brakes):
            raise TypeError(
                f"brakes must have engage_brakes()/release_brakes(), got {type(brakes).__name__}"
            )
        self._brakes = brakes

    def reset(self, state: RobotState) -> None:
        """Reset the wrapped controller, re-arm, forget trips and counters, and start the
        rate limiter from ``g(q)``.

        Raises:
            DimensionMismatch: If ``state`` does not fit the robot.
            NonFiniteValue: If ``state.q`` or ``state.v`` is not finite.
        """
        q = self.model.check_q(state.q)
        v = self.model.check_v(state.v)
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            raise NonFiniteValue("state.q" if not np.isfinite(q).all() else "state.v", q)
        self.inner.reset(state)
        self._mode = SafetyState.ARMED
        self._trips.clear()
        g = self.model.gravity(q)
        self._last_tau = np.minimum(np.maximum(g, self._neg_tau_max), self._tau_max)
        self._last_q, self._last_v = q.copy(), v.copy()
        self._last_t = -math.inf
        self._good_t = -math.inf
        self._good_tick = 0
        self.brakes_engaged_tick = None
        self._tick = 0
        self._stale = 0
        self._overrun_streak = 0
        self._hold_count = 0
        self.overruns = 0

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """Guarded joint torques [N·m]: the wrapped controller's while armed, the safe hold's
        or zero otherwise; always finite, saturated and rate-limited."""
        tick = self._tick
        self._tick = tick + 1
        if self._mode is not SafetyState.ARMED:
            return self._fallback(state)
        t = state.t
        if t > self._last_t:
            self._stale = 0
            self._last_t = t
        else:
            self._stale += 1
            if self._stale >= self.limits.stale_sensor_ticks:
                return self._trip(
                    state,
                    TripSource.SENSOR_WATCHDOG,
                    f"no new sensor reading for {self._stale} ticks (timestamp stuck at "
                    f"{self._last_t:.6f} s)",
                )
        q, v = state.q, state.v
        if type(ref) is JointReference:
            checks = _state_checks(q, v, self._bounds, ref.q, ref.v, ref.a)
        else:  # a task reference: its numbers are checked below, in Python
            checks = _OTHER_REFERENCE | _state_checks(
                q, v, self._bounds, self._zero, self._zero, self._zero
            )
        if state.wrench is not None and self._check_wrench:
            checks |= _WRENCH
        wall: FloatArray | None = None
        if checks:  # something to look at: the guards below, in order
            screened = self._screen(state, ref, checks, tick)
            if isinstance(screened, TorqueCommand):
                return screened
            wall = screened
        elif self._stale == 0:  # a new sound reading: what the hold would act on
            self._last_q, self._last_v, self._good_t, self._good_tick = q, v, t, tick
        try:
            if self._timed:
                start = self._clock()
                command = self.inner.compute(state, ref)
                self._count_overrun(self._clock() - start)
            else:
                command = self.inner.compute(state, ref)
            tau = command.tau
        except Exception as e:  # any fault of the wrapped law is a trip
            return self._trip(
                state,
                TripSource.CONTROLLER,
                f"{type(self.inner).__name__}.compute raised {type(e).__name__}: {e}",
            )
        if type(tau) is not np.ndarray or tau.shape != self._shape:
            return self._trip(
                state,
                TripSource.CONTROLLER,
                f"{type(self.inner).__name__}.compute returned {type(tau).__name__} "
                f"{getattr(tau, 'shape', '')}, expected a {self._shape} torque array",
            )
        if wall is not None:
            tau = tau + wall  # finite: the wall is (the state is)
        # The limited torque is kept (as the rate limit's next start) only if handed out.
        out, finite = self._limited(tau)
        if not finite:
            command_tau = command.tau
            return self._trip(
                state, TripSource.NON_FINITE, f"command is not finite: {command_tau.tolist()}"
            )
        if self._timed and self._overrun_streak >= self.limits.overrun_ticks:
            return self._trip(
                state,
                TripSource.OVERRUN,
                f"{type(self.inner).__name__}.compute overran its "
                f"{self.limits.compute_deadline * 1e6:.0f} µs deadline "
                f"{self._overrun_streak} ticks in a row",
            )
        self._last_tau = out
        return TorqueCommand(out)

    def _screen(
        self, state: RobotState, ref: Reference, checks: int, tick: int
    ) -> TorqueCommand | FloatArray | None:
        """The guards for what the state checks found, in order: a trip's torque, the margin
        band's wall torque, or ``None`` (nothing binds)."""
        q, v = state.q, state.v
        if checks & _STATE_WRONG_SIZE:
            name, wrong = ("state.q", q) if q.shape != self._shape else ("state.v", v)
            raise DimensionMismatch(name, self._shape, wrong.shape)
        if checks & (_Q_NOT_FINITE | _V_NOT_FINITE):
            name = "q" if checks & _Q_NOT_FINITE else "v"
            message = f"state.{name} is not finite: {q.tolist()}"
            return self._trip(state, TripSource.NON_FINITE, message)
        # A new finite reading is what the hold acts on should a guard below trip on it.
        if self._stale == 0:
            self._last_q, self._last_v, self._good_t, self._good_tick = q, v, state.t, tick
        wall: FloatArray | None = None
        if checks & _IN_MARGIN:
            wall = self._joint_guard(state)
            if wall is None:
                return self._trip_pending(state)
        if checks & _WRENCH and state.wrench is not None:
            w = state.wrench.tolist()
            force_sq = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
            moment_sq = w[3] * w[3] + w[4] * w[4] + w[5] * w[5]
            if not (force_sq <= self._force_max_sq and moment_sq <= self._moment_max_sq):
                return self._trip(
                    state,
                    TripSource.WRENCH_LIMIT,
                    f"tool wrench |f| = {math.sqrt(force_sq):.4g} N, |m| = "
                    f"{math.sqrt(moment_sq):.4g} N·m beyond the bounds "
                    f"{self.limits.force_max:g} N, {self.limits.moment_max:g} N·m",
                )
        # A joint reference of the wrong size is the law's to refuse (a trip after it runs);
        # its numbers are checked here all the same, as a task reference's are.
        unchecked = checks & (_OTHER_REFERENCE | _REFERENCE_WRONG_SIZE)
        if checks & _REFERENCE_NOT_FINITE or (unchecked and not _finite_reference(ref)):
            return self._trip(
                state, TripSource.NON_FINITE, f"reference at t={ref.t:.6f} s is not finite"
            )
        return wall

    def diagnostics(self) -> Mapping[str, FloatArray]:
        """The wrapped law's per-tick diagnostics (empty if it declares none)."""
        inner = self.inner
        return inner.diagnostics() if isinstance(inner, ReportsDiagnostics) else {}

    def trip(self, source: TripSource, reason: str, t: float | None = None) -> None:
        """Report a fault seen outside the layer (a lost robot link, an executor overrun, an
        e-stop): record it and go to the safe hold (a layer already holding or stopped stays
        so; the trip is still recorded).

        Args:
            source: What tripped.
            reason: One line saying what was wrong.
            t: Time [s] of the fault; the last reading's time when omitted.
        """
        when = self._last_t if t is None else float(t)
        self._record(when, source, reason)
        if self._mode is SafetyState.ARMED:
            self._enter_hold()

    def recover(self) -> None:
        """Re-arm after a trip: the wrapped controller is reset at the last finite state and
        the watchdogs restart; the rate limiter carries on from the last torque, so the
        hand-over is smooth. Trips stay recorded. A fault still present trips again on the
        next tick (e.g. a joint still beyond its hard limit)."""
        if self._mode is SafetyState.ARMED:
            return
        if self._brakes is not None and self.brakes_engaged_tick is not None:
            self._brakes.release_brakes()
            self.brakes_engaged_tick = None
        self.inner.reset(RobotState(t=self._last_t, q=self._last_q, v=self._last_v))
        self._mode = SafetyState.ARMED
        self._stale = 0
        self._overrun_streak = 0
        self._hold_count = 0
        logger.info("safety layer re-armed after %d trip(s)", len(self._trips))

    # ----------------------------------------------------------------------- internals

    def _limited(self, tau: FloatArray) -> tuple[FloatArray, bool]:
        """``tau`` saturated and rate-limited from the last torque (exactly ``tau`` when no
        bound binds), and whether ``tau`` was finite; in one compiled call."""
        if tau.dtype != np.float64:  # one compiled signature: float vectors
            tau = tau.astype(np.float64)
        out = np.empty(tau.shape)
        finite = _limit_into(
            tau, self._last_tau, self._delta_max, self._tau_max, self._rate_limited, out
        )
        return out, finite

    def _limit(self, tau: FloatArray) -> FloatArray:
        """:meth:`_limited`'s torque, kept as the rate limit's next start."""
        self._last_tau, _ = self._limited(tau)
        return self._last_tau

    def _count_overrun(self, elapsed: float) -> None:
        if elapsed > self.limits.compute_deadline:
            self.overruns += 1
            self._overrun_streak += 1
        else:
            self._overrun_streak = 0

    def _joint_guard(self, state: RobotState) -> FloatArray | None:
        """The wall torque for joints in the margin band, or None after queueing a trip."""
        q, v = state.q, state.v
        if not np.isfinite(v).all():
            self._pending = (TripSource.NON_FINITE, f"state.v is not finite: {v.tolist()}")
            return None
        speeding = np.abs(v) >= self.limits.velocity_max
        if speeding.any():
            j = int(np.flatnonzero(speeding)[0])
            self._pending = (
                TripSource.VELOCITY_LIMIT,
                f"joint index {j} velocity {v[j]:.4g} rad/s beyond its limit "
                f"±{self.limits.velocity_max[j]:.4g} rad/s",
            )
            return None
        outside = (q <= self._hard_lo) | (q >= self._hard_hi)
        if outside.any():
            j = int(np.flatnonzero(outside)[0])
            self._pending = (
                TripSource.JOINT_LIMIT,
                f"joint index {j} at {q[j]:.4g} rad reached its limit "
                f"[{self._hard_lo[j]:.4g}, {self._hard_hi[j]:.4g}] rad",
            )
            return None
        # Penetration into the band: positive below the lower soft limit, negative above the
        # upper one, so k·penetration pushes back inside; damping acts on outward motion only.
        below = np.maximum(self._soft_lo_array - q, 0.0)
        above = np.minimum(self._soft_hi_array - q, 0.0)
        penetration = below + above
        outward = np.where(penetration * v < 0.0, v, 0.0)
        wall: FloatArray = (
            self.limits.position_stiffness * penetration - self.limits.hold_damping * outward
        )
        return wall

    def _trip_pending(self, state: RobotState) -> TorqueCommand:
        source, reason = self._pending
        return self._trip(state, source, reason)

    def _trip(self, state: RobotState, source: TripSource, reason: str) -> TorqueCommand:
        self._record(state.t, source, reason)
        self._enter_hold()
        return self._fallback(state)

    def _record(self, t: float, source: TripSource, reason: str) -> None:
        trip = SafetyTrip(t=float(t), source=source, reason=reason, tick=max(self._tick - 1, 0))
        self._trips.append(trip)
        logger.warning("safety trip at t=%.6f s [%s]: %s", trip.t, source.value, reason)

    def _enter_hold(self) -> None:
        self._mode = SafetyState.HOLDING
        self._hold_count = 0
        self._hold_q, self._hold_v, self._hold_tick = self._last_q, self._last_v, self._good_tick

    def _fallback(self, state: RobotState) -> TorqueCommand:
        """The safe hold's torque while HOLDING (and STOPPED without brakes), zero once the
        brakes hold (all limited)."""
        if self.brakes_engaged_tick is not None:
            return TorqueCommand(self._limit(self._zero))
        q, v = state.q, state.v
        if (
            state.t > self._good_t
            and q.shape == self._shape
            and v.shape == self._shape
            and math.isfinite(sum(q.tolist()) + sum(v.tolist()))
        ):
            self._good_t, self._good_tick = state.t, self._tick - 1
            self._last_q, self._last_v = q, v
            self._hold_q, self._hold_v, self._hold_tick = q, v, self._tick - 1
        else:
            # No trustworthy reading: dead-reckon from the last good one up to this tick, with
            # the last torque applied (the ticks a frozen sensor hid before the watchdog
            # tripped get the last torque too: a few ms of the law's).
            h, q_hat, v_hat = self.control_period, self._hold_q, self._hold_v
            for _ in range(self._tick - 1 - self._hold_tick):
                v_hat = v_hat + h * self.model.forward_dynamics(q_hat, v_hat, self._last_tau)
                q_hat = q_hat + h * v_hat
            self._hold_q, self._hold_v, self._hold_tick = q_hat, v_hat, self._tick - 1
        if self._mode is SafetyState.HOLDING:
            self._hold_count += 1
            limits = self.limits
            # Blind, the hold is open loop around an unstable balance (a gravity error grows):
            # brake as soon as the predicted motion has died out, or after blind_hold_ticks.
            blind_ticks = self._hold_tick - self._good_tick
            done = self._hold_count > limits.hold_ticks or (
                blind_ticks > 0
                and (
                    blind_ticks > limits.blind_hold_ticks
                    or max(map(abs, self._hold_v.tolist())) < limits.brake_speed
                )
            )
            if done and self._stop():
                return TorqueCommand(self._limit(self._zero))
        hold = self.model.gravity(self._hold_q) - self.limits.hold_damping * self._hold_v
        return TorqueCommand(self._limit(hold))

    def _stop(self) -> bool:
        """Go to STOPPED, engaging the brakes if bound; whether they now hold the arm."""
        self._mode = SafetyState.STOPPED
        brakes = self._brakes
        if brakes is None:
            logger.warning(
                "safety layer stopped after %d ticks of safe hold; no brakes: the hold goes on",
                self._hold_count,
            )
            return False
        brakes.engage_brakes()
        self.brakes_engaged_tick = max(self._tick - 1, 0)
        logger.warning(
            "safety layer stopped after %d ticks of safe hold: brakes engaged", self._hold_count
        )
        return True


@kernel
def _limit_into(
    tau: FloatArray,
    last: FloatArray,
    delta: FloatArray,
    tau_max: FloatArray,
    rate_limited: bool,
    out: FloatArray,
) -> bool:
    """``out = min(max(tau, max(last − δ, −τmax)), min(last + δ, τmax))`` (without the rate
    limit: ``min(max(tau, −τmax), τmax)``): saturation and rate limit in one compiled call
    for six NumPy calls, with NumPy's maximum and minimum (NaN propagates) in the same
    order, so the same bits. Whether every entry of ``tau`` is finite."""
    finite = True
    for i in range(tau.shape[0]):
        if rate_limited:
            lower = np.maximum(last[i] - delta[i], -tau_max[i])
            upper = np.minimum(last[i] + delta[i], tau_max[i])
        else:
            lower, upper = -tau_max[i], tau_max[i]
        out[i] = np.minimum(np.maximum(tau[i], lower), upper)
        finite = finite and np.isfinite(tau[i])
    return finite


#: What :func:`_state_checks` found, as bits.
_Q_NOT_FINITE, _V_NOT_FINITE, _IN_MARGIN, _REFERENCE_NOT_FINITE = 1, 2, 4, 8
_STATE_WRONG_SIZE, _REFERENCE_WRONG_SIZE = 16, 32
#: What the layer adds to them: a reference other than a joint one, a wrench to bound.
_OTHER_REFERENCE, _WRENCH = 64, 128


@kernel
def _state_checks(
    q: FloatArray,
    v: FloatArray,
    bounds: FloatArray,
    q_ref: FloatArray,
    v_ref: FloatArray,
    a_ref: FloatArray,
) -> int:
    """The armed layer's per-tick checks in one compiled call, as bits: q or v not finite,
    a joint not strictly inside its soft position bounds and speed bounds (``bounds``' rows:
    lower, upper [rad], lower, upper [rad/s]; the margin band's guard then decides), and the
    joint reference not finite; or that q or v, or the reference, is not of the bounds' size
    (nothing read beyond an array: compiled code does not check bounds)."""
    n = bounds.shape[1]
    if q.shape[0] != n or v.shape[0] != n:
        return _STATE_WRONG_SIZE
    found = 0
    if q_ref.shape[0] != n or v_ref.shape[0] != n or a_ref.shape[0] != n:
        found = _REFERENCE_WRONG_SIZE
    for i in range(n):
        if not np.isfinite(q[i]):
            found |= _Q_NOT_FINITE
        if not np.isfinite(v[i]):
            found |= _V_NOT_FINITE
        inside = bounds[0, i] < q[i] < bounds[1, i] and bounds[2, i] < v[i] < bounds[3, i]
        if not inside:
            found |= _IN_MARGIN
        if found & _REFERENCE_WRONG_SIZE:
            continue
        if not (np.isfinite(q_ref[i]) and np.isfinite(v_ref[i]) and np.isfinite(a_ref[i])):
            found |= _REFERENCE_NOT_FINITE
    return found


def _finite_reference(ref: Reference) -> bool:
    """Whether every number of the reference is finite (a sum is NaN or inf if any is)."""
    if isinstance(ref, JointReference):
        return math.isfinite(sum(ref.q.tolist()) + sum(ref.v.tolist()) + sum(ref.a.tolist()))
    total = (
        float(ref.pose.translation.sum())
        + float(ref.pose.rotation.sum())
        + sum(ref.twist.tolist())
        + sum(ref.acceleration.tolist())
        + sum(ref.posture.tolist())
    )
    if ref.wrench is not None:
        total += sum(ref.wrench.tolist())
    return math.isfinite(total)
