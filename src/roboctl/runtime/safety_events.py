"""What the safety layer reports: its mode, and the trips that changed it."""

from __future__ import annotations

import enum
from typing import NamedTuple


class SafetyState(enum.Enum):
    """The safety layer's state machine.

    ``ARMED → HOLDING`` on any trip; ``HOLDING → STOPPED`` after ``SafetyLimits.hold_ticks``
    ticks; back to ``ARMED`` only through an explicit ``recover()`` (or ``reset()``, which
    starts a new run). There is no automatic re-arming.
    """

    ARMED = "armed"
    """The wrapped controller's torques reach the robot, saturated and rate-limited."""
    HOLDING = "holding"
    """Controlled stop: ``τ = g(q̂) − D q̂̇`` (gravity compensation plus joint damping) on the
    reading while it is trustworthy, on the state the hold predicts from the last good one
    while it is not (a frozen or non-finite sensor); the wrapped controller is no longer
    called."""
    STOPPED = "stopped"
    """The brakes hold the arm (the plant's, engaged by the layer) and the torque ramps to
    zero at the torque-rate limit; without brakes the hold goes on (zero torque would drop
    the arm)."""


class TripSource(enum.Enum):
    """Which guard of the safety layer (or which outside party) tripped."""

    NON_FINITE = "non-finite"
    """NaN or infinity in the state, the reference or the command."""
    JOINT_LIMIT = "joint-limit"
    """A joint at or beyond its (hard) position limit."""
    VELOCITY_LIMIT = "velocity-limit"
    """A joint faster than its velocity limit."""
    WRENCH_LIMIT = "wrench-limit"
    """The measured tool force or moment beyond its bound (an F/T spike, a collision)."""
    SENSOR_WATCHDOG = "sensor-watchdog"
    """No new sensor reading (the same timestamp) for too many ticks."""
    CONTROLLER = "controller"
    """The wrapped controller raised, or returned something that is not a torque vector."""
    OVERRUN = "overrun"
    """The wrapped controller overran its compute deadline too many ticks in a row."""
    COMMUNICATION = "communication"
    """The robot link lost contact (reported by the loop through ``trip()``)."""
    EXTERNAL = "external"
    """Anything else the loop reports through ``trip()`` (an e-stop, an executor fault)."""


class SafetyTrip(NamedTuple):
    """One trip of the safety layer.

    Attributes:
        t: State time [s] of the tick that tripped (the reading's clock).
        source: Which guard tripped.
        reason: One line saying what was wrong.
        tick: Index of the tick since the last ``reset`` (0-based).
    """

    t: float
    source: TripSource
    reason: str
    tick: int
